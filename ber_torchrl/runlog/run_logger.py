"""One run's log in its directory: ``metrics.csv``, ``run.rrd``, and its progress bar or lines
(and TorchRL's loggers, where the run names any: ``runlog.loggers``).

A value that does not exist for an epoch (a loss during warm-up, the backward success of an
epoch without a backward trial) is an empty cell in the CSV and no point in the recording.

Rows are flushed as each epoch ends, so a run that dies keeps every finished epoch. The
recording is written in segments, one per checkpoint: :meth:`RunLogger.end_segment` closes
the current file (a Rerun file is readable only once closed, with its footer) before each
checkpoint is written, and the next thing logged opens the next file. So a run killed in any
way (SIGKILL, a power cut) leaves every segment up to its last checkpoint whole, and only the
one after it unfinished. ``run.rrd`` holds the epochs from 0, ``run.resume<epoch>.rrd`` those
from the checkpoint at ``epoch`` on (the last one, after the final checkpoint, the summary).
All have the run's recording id, so that the viewer shows them as one run
(``rerun <run>/run*.rrd``); each run has its own id, so that several runs opened together
stay apart. A resumed run (``start_epoch > 0``) first drops the rows after its checkpoint,
which it will run again, and records them again into the segment that starts there, over
the unfinished one. :meth:`RunLogger.discard` takes a resumed run's additions back (a resume
that failed before its first checkpoint).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable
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
        self.recording_id = recording_id or run_name
        self.rerun_enabled = rerun_enabled
        self.recording: rr.RecordingStream | None = None  # the open segment
        self.recording_path: Path | None = None  # its file
        self._replaced: bytes | None = None  # the file the first segment was written over
        self.next_epoch = start_epoch  # the first epoch not logged yet
        self.progress = Progress(epochs, start_epoch, run_name, show_progress, progress_seconds)

    def _segment(self, epoch: int) -> rr.RecordingStream | None:
        """The open segment of the recording, opened at ``epoch`` if none is; None without
        Rerun."""
        if self.recording is None and self.rerun_enabled:
            name = "run.rrd" if epoch == 0 else f"run.resume{epoch}.rrd"
            first = self.recording_path is None
            self.recording_path = self.run_dir / name
            if first and self.recording_path.is_file():  # for discard()
                self._replaced = self.recording_path.read_bytes()
            self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
            self.recording.send_recording_name(self.run_dir.name)
            self.recording.save(str(self.recording_path))
        return self.recording

    def end_segment(self) -> None:
        """Close the recording's open segment (before a checkpoint is written), so that its
        file is whole; the next thing logged opens the next one."""
        if self.recording is not None:
            self.recording.flush()
            self.recording.disconnect()
            self.recording = None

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
        epoch = int(row["epoch"])
        scalars = {
            k: float(v)
            for k, v in row.items()
            if k != "epoch" and k not in missing and not isinstance(v, str)
        }
        recording = self._segment(epoch)
        if recording is not None:
            recording.set_time("epoch", sequence=epoch)
            for key, value in scalars.items():
                recording.log(f"train/{key}", rr.Scalars(value))
        if self.loggers is not None:
            self.loggers.log_epoch(epoch, scalars)
        self.next_epoch = epoch + 1
        self.progress.update(row.get("success_mean50", row["success"]))

    def log_tensor(self, epoch: int, path: str, value: np.ndarray) -> None:
        """Log an array (e.g. an episode's states, time × features) at ``epoch``."""
        self._log_at(epoch, path, rr.Tensor, value)

    def log_lines(self, epoch: int, path: str, strips: list[np.ndarray]) -> None:
        """Log 2-D polylines (paths, body shapes) at ``epoch``."""
        self._log_at(epoch, path, rr.LineStrips2D, strips)

    def log_points(self, epoch: int, path: str, points: np.ndarray) -> None:
        """Log 2-D points (targets) at ``epoch``."""
        self._log_at(epoch, path, rr.Points2D, points)

    def _log_at(self, epoch: int, path: str, archetype: Callable[[Any], Any], data: Any) -> None:
        recording = self._segment(epoch)
        if recording is not None:
            recording.set_time("epoch", sequence=epoch)
            recording.log(path, archetype(data))

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """Finish the recording (with the summary's figures, if given, in a segment of their
        own after the final checkpoint) and the bar."""
        self.progress.close()
        if self._csv_file is not None:
            self._csv_file.close()
        if self.loggers is not None:
            self.loggers.close(summary)
        figures = {k: v for k, v in (summary or {}).items() if isinstance(v, int | float)}
        recording = self._segment(self.next_epoch) if figures else self.recording
        if recording is not None:
            for key, value in figures.items():
                recording.log(f"summary/{key}", rr.Scalars(float(value)), static=True)
        self.end_segment()

    def discard(self) -> None:
        """Take back what this resumed run added: its rows of ``metrics.csv``, its segment
        of the recording (the segment it wrote over, a finished run's summary or a killed
        run's unfinished one, put back) and the loggers'; used when the resume fails before
        its first checkpoint."""
        loggers, self.loggers = self.loggers, None
        self.close()
        if loggers is not None:
            loggers.discard()
        if self._before_columns is not None:
            before = self._before_columns
            write_atomically(self.metrics_path, lambda f: f.write(before))
        elif self._metrics_size and self.metrics_path.is_file():
            os.truncate(self.metrics_path, self._metrics_size)
        if self._replaced is not None:
            replaced = self._replaced
            write_atomically(self.recording_path, lambda f: f.write(replaced))
        elif self.recording_path is not None:
            self.recording_path.unlink(missing_ok=True)
