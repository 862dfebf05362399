"""Run outputs: metrics.csv, summary.json, a Rerun recording and a progress bar."""

from ber_torchrl.runlog.run_logger import RunLogger

__all__ = ["RunLogger"]
