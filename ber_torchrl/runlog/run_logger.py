"""One run's log in its directory: ``metrics.csv``, ``run.rrd``, and its progress bar or lines
(and TorchRL's loggers, where the run names any: ``runlog.loggers``).

A value that does not exist for an epoch (a loss during warm-up, the backward success of an
epoch without a backward trial) is an empty cell in the CSV and no point in the recording.

Rows are flushed as each epoch ends, so a run that dies keeps every finished epoch. A resumed
run (``start_epoch > 0``) first drops the rows after its checkpoint, which it will run again,
and records into ``run.resume<epoch>.rrd`` beside ``run.rrd`` under the run's recording id,
so that the viewer shows the pieces as one run (``rerun run*.rrd``). Each run has its own id,
so that several runs opened together stay apart. :meth:`RunLogger.discard` takes a resumed
run's additions back (a resume that failed before its first checkpoint).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from ber_torchrl.run_directory import METRICS_NAME, write_atomically, write_text_atomically
from ber_torchrl.runlog.loggers import Loggers
from ber_torchrl.runlog.progress import Progress

APPLICATION_ID = "ber_torchrl"


class RunLogger:
    """Writes per-epoch metrics to CSV, Rerun (``epoch`` timeline) and ``loggers`` (opened
    for this run: ``runlog.loggers.open_loggers``), and shows progress (``show_progress``:
    the bar, or plain lines every ``progress_seconds``; None: the bar at a terminal)."""

    def __init__(
        self,
        run_dir: Path,
        epochs: int,
        run_name: str,
        recording_id: str | None = None,
        rerun_enabled: bool = True,
        show_progress: bool | None = None,
        start_epoch: int = 0,
        progress_seconds: float = 60.0,
        loggers: Loggers | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.loggers = loggers
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.metrics_path = self.run_dir / METRICS_NAME
        self._csv_file = None
        self._csv_writer: csv.DictWriter | None = None
        self._metrics_size = 0  # metrics.csv's size once the resumed run's rows are dropped
        self._before_columns: bytes | None = None  # metrics.csv then, if columns were added
        if start_epoch > 0:
            self._keep_rows_before(start_epoch)
        self.recording: rr.RecordingStream | None = None
        self.recording_path: Path | None = None
        if rerun_enabled:
            name = "run.rrd" if start_epoch == 0 else f"run.resume{start_epoch}.rrd"
            self.recording_path = self.run_dir / name
            self.recording = rr.RecordingStream(
                APPLICATION_ID, recording_id=recording_id or run_name
            )
            self.recording.send_recording_name(self.run_dir.name)
            self.recording.save(str(self.recording_path))
        self.progress = Progress(epochs, start_epoch, run_name, show_progress, progress_seconds)

    def _keep_rows_before(self, epoch: int) -> None:
        """Rewrite metrics.csv (atomically) with the rows of epochs before ``epoch``."""
        with self.metrics_path.open(newline="") as f:
            reader = csv.DictReader(f)
            fieldnames = reader.fieldnames or []
            rows = [row for row in reader if int(row["epoch"]) < epoch]
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=fieldnames)
        writer.writeheader()
        writer.writerows(rows)
        if text.getvalue().encode() != self.metrics_path.read_bytes():
            write_text_atomically(self.metrics_path, text.getvalue())
        self._metrics_size = self.metrics_path.stat().st_size
        self._csv_file = self.metrics_path.open("a", newline="")
        self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=fieldnames)

    def _add_columns(self, names: list[str]) -> None:
        """Rewrite metrics.csv (atomically) with new empty columns: a run resumed by a version
        that logs more than the one that started it."""
        self._csv_file.close()
        if self._metrics_size and self._before_columns is None:  # for discard()
            self._before_columns = self.metrics_path.read_bytes()[: self._metrics_size]
        with self.metrics_path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        fieldnames = [*self._csv_writer.fieldnames, *names]
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=fieldnames, restval="")
        writer.writeheader()
        writer.writerows(rows)
        write_text_atomically(self.metrics_path, text.getvalue())
        self._csv_file = self.metrics_path.open("a", newline="")
        self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=fieldnames)

    def log_epoch(self, row: dict[str, float | str]) -> None:
        """Append one epoch's row (its ``epoch`` key sets the Rerun time; text cells, such as
        ``episode_successes``, go to metrics.csv only)."""
        if self._csv_writer is None:
            self._csv_file = self.metrics_path.open("w", newline="")
            self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=list(row))
            self._csv_writer.writeheader()
        new = [key for key in row if key not in self._csv_writer.fieldnames]
        if new:
            self._add_columns(new)
        missing = {k for k, v in row.items() if isinstance(v, float) and math.isnan(v)}
        try:
            self._csv_writer.writerow({k: "" if k in missing else v for k, v in row.items()})
            self._csv_file.flush()
        except OSError as error:  # a full disk: name the file
            raise OSError(error.errno, error.strerror, str(self.metrics_path)) from error
        scalars = {
            k: float(v)
            for k, v in row.items()
            if k != "epoch" and k not in missing and not isinstance(v, str)
        }
        if self.recording is not None:
            self.recording.set_time("epoch", sequence=int(row["epoch"]))
            for key, value in scalars.items():
                self.recording.log(f"train/{key}", rr.Scalars(value))
        if self.loggers is not None:
            self.loggers.log_epoch(int(row["epoch"]), scalars)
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
        """Finish the recording (with the summary's figures, if given) and the bar."""
        self.progress.close()
        if self._csv_file is not None:
            self._csv_file.close()
        if self.loggers is not None:
            self.loggers.close(summary)
        if self.recording is not None:
            for key, value in (summary or {}).items():
                if isinstance(value, int | float):
                    self.recording.log(f"summary/{key}", rr.Scalars(float(value)), static=True)
            self.recording.flush()
            self.recording.disconnect()

    def discard(self) -> None:
        """Take back what this resumed run added: its rows of ``metrics.csv`` and its piece of
        the recording and the loggers'; used when the resume fails before its first
        checkpoint."""
        loggers, self.loggers = self.loggers, None
        self.close()
        if loggers is not None:
            loggers.discard()
        if self._before_columns is not None:
            before = self._before_columns
            write_atomically(self.metrics_path, lambda f: f.write(before))
        elif self._metrics_size and self.metrics_path.is_file():
            os.truncate(self.metrics_path, self._metrics_size)
        if self.recording_path is not None and self.recording_path.name != "run.rrd":
            self.recording_path.unlink(missing_ok=True)
