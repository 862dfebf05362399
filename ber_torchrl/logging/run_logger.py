"""One run's outputs in its directory: ``metrics.csv``, ``summary.json``, ``run.rrd``.

Rows are flushed as each epoch ends, so a run that dies keeps every finished epoch.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
from tqdm import tqdm

APPLICATION_ID = "ber_torchrl"


class RunLogger:
    """Writes per-epoch metrics to CSV and Rerun (``epoch`` timeline) and drives the bar."""

    def __init__(
        self,
        run_dir: Path,
        epochs: int,
        run_name: str,
        rerun_enabled: bool = True,
        show_progress: bool | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.metrics_path = self.run_dir / "metrics.csv"
        self._csv_file = None
        self._csv_writer: csv.DictWriter | None = None
        self.recording: rr.RecordingStream | None = None
        if rerun_enabled:
            self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=run_name)
            self.recording.save(str(self.run_dir / "run.rrd"))
        # The bar is for people at a terminal; logs and pipes stay clean.
        quiet = not sys.stdout.isatty() if show_progress is None else not show_progress
        self.progress = tqdm(total=epochs, desc=run_name, unit="epoch", disable=quiet)

    def log_epoch(self, row: dict[str, float]) -> None:
        """Append one epoch's row (its ``epoch`` key sets the Rerun time)."""
        if self._csv_writer is None:
            self._csv_file = self.metrics_path.open("w", newline="")
            self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=list(row))
            self._csv_writer.writeheader()
        self._csv_writer.writerow(row)
        self._csv_file.flush()
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=int(row["epoch"]))
            for key, value in row.items():
                if key != "epoch":
                    self.recording.log(f"train/{key}", rr.Scalars(float(value)))
        self.progress.set_postfix(success=f"{row.get('success_mean50', row['success']):.2f}")
        self.progress.update(1)

    def log_tensor(self, epoch: int, path: str, value: np.ndarray) -> None:
        """Log an array (e.g. an episode's states, time × features) at ``epoch``."""
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=epoch)
            self.recording.log(path, rr.Tensor(value))

    def log_lines(self, epoch: int, path: str, strips: list[np.ndarray]) -> None:
        """Log 2-D polylines (paths, body shapes) at ``epoch``."""
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=epoch)
            self.recording.log(path, rr.LineStrips2D(strips))

    def close(self, summary: dict[str, Any]) -> None:
        """Write ``summary.json`` and finish the recording and the bar."""
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        self.progress.close()
        if self._csv_file is not None:
            self._csv_file.close()
        if self.recording is not None:
            for key, value in summary.items():
                if isinstance(value, int | float):
                    self.recording.log(f"summary/{key}", rr.Scalars(float(value)), static=True)
            self.recording.flush()
            self.recording.disconnect()
