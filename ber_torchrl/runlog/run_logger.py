"""One run's outputs in its directory: ``metrics.csv``, ``summary.json``, ``run.rrd``.

A value that does not exist for an epoch (a loss during warm-up, the backward success of an
epoch without a backward trial) is an empty cell in the CSV and no point in the recording.

Rows are flushed as each epoch ends, so a run that dies keeps every finished epoch. A resumed
run (``start_epoch > 0``) first drops the rows after its checkpoint, which it will run again,
and records into ``run.resume<epoch>.rrd`` beside ``run.rrd`` under the same recording id, so
that the viewer shows the pieces as one run (``rerun run*.rrd``).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from ber_torchrl.runlog.progress import Progress

APPLICATION_ID = "ber_torchrl"


class RunLogger:
    """Writes per-epoch metrics to CSV and Rerun (``epoch`` timeline) and shows progress
    (``show_progress``: the bar, or plain lines every ``progress_seconds``; None: the bar at
    a terminal)."""

    def __init__(
        self,
        run_dir: Path,
        epochs: int,
        run_name: str,
        rerun_enabled: bool = True,
        show_progress: bool | None = None,
        start_epoch: int = 0,
        progress_seconds: float = 60.0,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.metrics_path = self.run_dir / "metrics.csv"
        self._csv_file = None
        self._csv_writer: csv.DictWriter | None = None
        if start_epoch > 0:
            self._keep_rows_before(start_epoch)
        self.recording: rr.RecordingStream | None = None
        if rerun_enabled:
            name = "run.rrd" if start_epoch == 0 else f"run.resume{start_epoch}.rrd"
            self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=run_name)
            self.recording.save(str(self.run_dir / name))
        self.progress = Progress(epochs, start_epoch, run_name, show_progress, progress_seconds)

    def _keep_rows_before(self, epoch: int) -> None:
        """Rewrite metrics.csv (atomically) with the rows of epochs before ``epoch``."""
        with self.metrics_path.open(newline="") as f:
            reader = csv.DictReader(f)
            fieldnames = reader.fieldnames or []
            rows = [row for row in reader if int(row["epoch"]) < epoch]
        tmp = self.metrics_path.with_suffix(".tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fieldnames)
            writer.writeheader()
            writer.writerows(rows)
        tmp.replace(self.metrics_path)
        self._csv_file = self.metrics_path.open("a", newline="")
        self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=fieldnames)

    def log_epoch(self, row: dict[str, float]) -> None:
        """Append one epoch's row (its ``epoch`` key sets the Rerun time)."""
        if self._csv_writer is None:
            self._csv_file = self.metrics_path.open("w", newline="")
            self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=list(row))
            self._csv_writer.writeheader()
        missing = {k for k, v in row.items() if isinstance(v, float) and math.isnan(v)}
        self._csv_writer.writerow({k: "" if k in missing else v for k, v in row.items()})
        self._csv_file.flush()
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=int(row["epoch"]))
            for key, value in row.items():
                if key != "epoch" and key not in missing:
                    self.recording.log(f"train/{key}", rr.Scalars(float(value)))
        self.progress.update(row.get("success_mean50", row["success"]))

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

    def log_points(self, epoch: int, path: str, points: np.ndarray) -> None:
        """Log 2-D points (targets) at ``epoch``."""
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=epoch)
            self.recording.log(path, rr.Points2D(points))

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """Finish the recording and the bar; with a summary, write ``summary.json``."""
        if summary is not None:
            (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        self.progress.close()
        if self._csv_file is not None:
            self._csv_file.close()
        if self.recording is not None:
            for key, value in (summary or {}).items():
                if isinstance(value, int | float):
                    self.recording.log(f"summary/{key}", rr.Scalars(float(value)), static=True)
            self.recording.flush()
            self.recording.disconnect()
