"""TorchRL's loggers (``torchrl.record.loggers``) beside metrics.csv and the Rerun recording.

Each writes under the run directory's ``loggers/``: ``csv/scalars/train/<column>.csv``
(TorchRL's ``CSVLogger``: ``step,value`` lines), ``tensorboard/`` (event files) and
``wandb/`` (W&B's run folders; offline ones for ``wandb sync``). An epoch's numeric cells
are scalars ``train/<column>`` at step = the epoch, as on Rerun's ``epoch`` timeline; the
summary's figures are ``summary/<key>`` at step = the epochs run.

A resumed run (``start_epoch > 0``) appends to the same logs and logs its epochs again from
``start_epoch`` on: the CSV files first drop their rows from there, the event files of an
earlier session are purged from there (``SummaryWriter``'s ``purge_step``, which TorchRL's
``TensorboardLogger`` does not pass: :class:`PurgingTensorboardLogger`), and W&B resumes the
run of the same id (the run's recording id). W&B cannot take rows back: epochs logged after
the last checkpoint of a killed run show twice there (a stopped run checkpoints at its end).
:meth:`Loggers.discard` takes a session's additions back, as ``RunLogger.discard`` does.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from torchrl.record.loggers import CSVLogger, Logger, TensorboardLogger, WandbLogger

from ber_torchrl.run_directory import LOGGERS_DIR, remove_empty_dirs, write_text_atomically


class PurgingTensorboardLogger(TensorboardLogger):
    """TorchRL's ``TensorboardLogger`` whose writer hides what earlier writers logged at
    steps ``>= purge_step`` (None: nothing), so that a resumed run's steps read once each."""

    def __init__(self, exp_name: str, log_dir: str, purge_step: int | None = None) -> None:
        self.purge_step = purge_step  # read by _create_experiment, which __init__ calls
        super().__init__(exp_name=exp_name, log_dir=log_dir)

    def _create_experiment(self):
        from torch.utils.tensorboard import SummaryWriter

        log_dir = os.path.join(self.log_dir, self.exp_name)
        return SummaryWriter(log_dir=log_dir, purge_step=self.purge_step)


def wandb_mode(mode: str, environ: Mapping[str, str]) -> str | None:
    """W&B's mode for ``wandb.mode``: ``auto`` leaves it to ``WANDB_MODE`` where that is set
    (None), is online where ``WANDB_API_KEY`` is set, and offline otherwise (no account)."""
    if mode != "auto":
        return mode
    if "WANDB_MODE" in environ:
        return None
    return "online" if environ.get("WANDB_API_KEY") else "offline"


def drop_csv_rows_from(folder: Path, step: int) -> None:
    """Rewrite each ``step,value`` file under ``folder`` without its rows at ``step`` or later."""
    for path in sorted(folder.rglob("*.csv")):
        lines = path.read_text().splitlines(keepends=True)
        kept = [line for line in lines if int(line.split(",", 1)[0]) < step]
        if len(kept) < len(lines):
            write_text_atomically(path, "".join(kept))


def _contents(folder: Path) -> dict[Path, int | str]:
    """Each file's size and each link's target under ``folder``: what :meth:`Loggers.discard`
    puts back."""
    if not folder.is_dir():
        return {}
    return {
        p: os.readlink(p) if p.is_symlink() else p.stat().st_size
        for p in folder.rglob("*")
        if p.is_symlink() or p.is_file()
    }


class Loggers:
    """The run's TorchRL loggers, by name, writing under ``folder`` (``<run dir>/loggers``)."""

    def __init__(
        self, loggers: Mapping[str, Logger], folder: Path, before: dict[Path, int | str]
    ) -> None:
        self.loggers, self.folder = dict(loggers), folder
        self._before = before  # ``folder``'s contents before these loggers opened

    def log_epoch(self, epoch: int, scalars: Mapping[str, float]) -> None:
        """One epoch's scalars, as ``train/<name>`` at step ``epoch``."""
        metrics = {f"train/{name}": value for name, value in scalars.items()}
        for logger in self.loggers.values():
            logger.log_metrics(metrics, step=epoch)

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Log the summary's numbers (``summary/<key>`` at step = its ``epochs``), then close."""
        figures = {
            f"summary/{key}": float(value)
            for key, value in (summary or {}).items()
            if isinstance(value, int | float) and not isinstance(value, bool)
        }
        for logger in self.loggers.values():
            if figures:
                logger.log_metrics(figures, step=summary.get("epochs"))
            logger.close()

    def discard(self) -> None:
        """Close, and put ``folder`` back as it was when this session opened it."""
        self.close()
        for path, now in _contents(self.folder).items():
            before = self._before.get(path)
            if before is None or isinstance(now, str):
                path.unlink()
                if isinstance(before, str):
                    path.symlink_to(before)
            elif now > before:
                os.truncate(path, before)
        remove_empty_dirs(self.folder)


def open_loggers(
    names: Sequence[str],
    run_dir: Path,
    run_name: str,
    run_id: str,
    start_epoch: int = 0,
    wandb_project: str = "ber_torchrl",
    wandb_mode_name: str = "auto",
    hparams: Mapping[str, Any] | None = None,
) -> Loggers:
    """The loggers ``names`` (csv, tensorboard, wandb) for the run in ``run_dir``, whose W&B
    run is ``run_id`` named ``run_name`` with ``hparams`` as its config; from ``start_epoch``
    on when resumed."""
    folder = Path(run_dir) / LOGGERS_DIR
    if "csv" in names and start_epoch > 0:
        drop_csv_rows_from(folder / "csv", start_epoch)
    before = _contents(folder)
    loggers: dict[str, Logger] = {}
    for name in names:
        if name == "csv":
            loggers[name] = CSVLogger(exp_name="csv", log_dir=str(folder))
        elif name == "tensorboard":
            purge = start_epoch if start_epoch > 0 else None
            loggers[name] = PurgingTensorboardLogger("tensorboard", str(folder), purge)
        elif name == "wandb":
            mode = wandb_mode(wandb_mode_name, os.environ)
            loggers[name] = WandbLogger(
                exp_name=run_name,
                save_dir=str(folder),
                id=run_id,
                project=wandb_project,
                config=dict(hparams or {}),
                # W&B's own three lines say where its run is; the terminal's output stays ours
                settings={"console": "off", "quiet": True},
                **({} if mode is None else {"mode": mode}),
            )
        else:
            raise ValueError(f"no logger {name!r}; one of csv, tensorboard, wandb")
    return Loggers(loggers, folder, before)
