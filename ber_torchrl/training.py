"""A run of Algorithm 1: its epochs (``algorithm.run_epoch``), for any learner and replay
scheme, and what a run needs around them.

The paper's epoch is one episode: ``episodes`` counts them, B = ``task.num_envs`` per epoch
here. Around the epochs this module keeps the run: the metrics of each, the 50-episode
window, periodic tests, the hand-over of a branch, and a checkpoint every
``checkpoint_every`` epochs and when asked to stop (SIGINT, SIGTERM), at an epoch boundary;
``resume`` continues from there. A failure is told apart from a bug (``failures``).
"""

from __future__ import annotations

import json
import signal
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torchrl.envs import EnvBase

from ber_torchrl.algorithm import run_epoch
from ber_torchrl.branch import first_difference, lineage
from ber_torchrl.build import build_parts, loggers_from_config
from ber_torchrl.checkpoint import (
    CheckpointError,
    LoopState,
    apply_learner_settings,
    checkpoint_state,
    learner_settings,
    read_checkpoint,
    restore_checkpoint,
    save_checkpoint,
    save_snapshot,
)
from ber_torchrl.config import Config
from ber_torchrl.episodes import SUCCESSES_COLUMN, extend_window, paper_episode, parse_successes
from ber_torchrl.evaluation.protocol import greedy_test, test_env
from ber_torchrl.failures import BranchFailed, is_bug, run_failure
from ber_torchrl.origin import ORIGIN_NAME, recorded
from ber_torchrl.run_directory import (
    CHECKPOINT_NAME,
    CONFIG_NAME,
    SUMMARY_NAME,
    write_marker,
    write_text_atomically,
)
from ber_torchrl.runlog import RunLogger
from ber_torchrl.runlog.episode import log_episode


def seed_everything(seed: int) -> None:
    """Seed torch's global generator (exploration, minibatch sampling) and NumPy's."""
    torch.manual_seed(seed)
    np.random.seed(seed)


@contextmanager
def _stop_requests() -> Iterator[list[int]]:
    """SIGINT/SIGTERM ask the loop to stop at the next epoch boundary (checkpointed)."""
    requested: list[int] = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sig in previous:
            signal.signal(sig, lambda number, frame: requested.append(number))
    except ValueError:  # not the main thread: leave the handlers alone
        previous = {}
    try:
        yield requested
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def train(
    config: Config,
    run_dir: Path,
    run_name: str = "run",
    resume: bool = False,
    bar: bool | None = None,
    starting: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train as ``config`` says, writing metrics, recording and summary into ``run_dir``.

    With ``resume``, continue from ``run_dir``'s checkpoint. The checkpoint is read, checked
    against ``config`` and restored before anything in ``run_dir`` changes, and a resumed
    run's ``config.yaml`` and ``summary.json`` change only once its first checkpoint is
    written: a resume or extension that fails before that leaves the run as it was (its
    ``metrics.csv`` cut back, its new recording piece removed). Progress shows as a bar at a
    terminal, else as a line every ``config.progress_seconds`` (``bar=False``: lines always,
    as in a sweep); ``starting`` is told the first epoch once the run is restored. Returns
    the summary, or ``{"stopped_at_epoch": i, "signal": number}`` when a stop was requested.
    Raises :class:`NumericsError`, :class:`WriteFailed`,
    :class:`OutOfMemory`, ``CheckpointError`` (before anything is written), or an unexpected
    exception after a checkpoint where the state is between epochs (its notes name the last
    checkpoint).
    """
    run_dir = Path(run_dir)
    seed_everything(config.seed)
    run = _Run(config, run_dir, [(config, 0)] if resume else lineage(config))
    if resume:
        path = run_dir / CHECKPOINT_NAME
        state = read_checkpoint(run_dir, config)
        run.loop = restore_checkpoint(state, run.learner, run.replay, run.env, path)
        run.checkpoint_epoch = run.first_epoch = run.loop.epoch
        run.started -= run.loop.wall_s
    else:
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            write_marker(run_dir)  # first: the directory is a run's from now on
            run.loop.recording_id = f"{run_name}-{uuid.uuid4().hex[:8]}"
            run.commit()
        except BaseException as error:
            raise run.failed(error) from None
    loop = run.loop
    run_id = loop.recording_id or run_name
    if starting is not None:
        starting(loop.epoch)
    try:
        with _stop_requests() as stop:
            run.logger = RunLogger(
                run_dir,
                config.epochs,
                run_name,
                recording_id=run_id,
                rerun_enabled=config.rerun.enabled,
                show_progress=bar,
                start_epoch=loop.epoch,
                progress_seconds=config.progress_seconds,
                loggers=loggers_from_config(config, run_dir, run_name, run_id, loop.epoch),
            )
            for epoch in range(loop.epoch, config.epochs):
                run.epoch(epoch)
                if stop:
                    replaying = run.replaying
                    if not replaying and run.checkpoint_epoch != loop.epoch:
                        run.save_checkpoint()
                    run.logger.close()
                    return {
                        "stopped_at_epoch": loop.epoch,
                        "signal": stop[0],
                        "replaying": replaying,
                    }
        run.save_checkpoint()
        summary = {
            "epochs": loop.epoch,
            "env_steps": loop.env_steps,
            "wall_s": loop.wall_s,
            "final_success_mean50": float(np.mean(loop.window)),
            "epochs_to_90": loop.epochs_to_90,
            "episodes_to_90": loop.episodes_to_90,
            "env_steps_to_90": loop.env_steps_to_90,
            **(
                greedy_test(config, run.learner, config.eval_episodes)
                if config.eval_episodes
                else {}
            ),
        }
        write_text_atomically(run_dir / SUMMARY_NAME, json.dumps(summary, indent=2) + "\n")
        run.logger.close(summary)
        return summary
    except BaseException as error:
        raise run.failed(error) from None


class _Run:
    """One run's state between epochs: the loop counters, the last checkpoint on disk, and
    whether the directory's config and summary are this run's yet (:meth:`commit`).

    ``segments`` are the configs its epochs run with (``branch.lineage``): a branch runs its
    parent's first, and hands the state over to its own at its branch epoch."""

    def __init__(self, config: Config, run_dir: Path, segments: list[tuple[Config, int]]):
        self.config, self.run_dir = config, run_dir
        self.current = segments[0][0]  # the config the epochs now run with
        self.upcoming = segments[1:]  # the hand-overs still to come: (config, epoch)
        self.learner, self.replay, self.env = build_parts(self.current)
        self.loop = LoopState()
        self.logger: RunLogger | None = None
        self.checkpoint_epoch: int | None = None  # the epoch of the checkpoint on disk
        self.committed = False  # config.yaml is this run's, and summary.json no longer stale
        self.first_epoch = 0  # the epoch this process started from (a resume's, or 0)
        self.test_env: EnvBase | None = None  # eval_every's, built at its first test
        self.at_boundary = True  # the state is between epochs: a checkpoint may be taken
        self.started = time.perf_counter()
        self.checkpointed = time.monotonic()

    def commit(self) -> None:
        """Write this run's config.yaml and where it ran (origin.json), and drop a summary it
        has outgrown."""
        yaml = OmegaConf.to_yaml(OmegaConf.structured(self.config))
        write_text_atomically(self.run_dir / CONFIG_NAME, yaml)
        origin = recorded(self.run_dir, self.first_epoch)
        write_text_atomically(self.run_dir / ORIGIN_NAME, origin)
        (self.run_dir / SUMMARY_NAME).unlink(missing_ok=True)
        self.committed = True

    @property
    def replaying(self) -> bool:
        """Still replaying a branch's parent: no checkpoint, which would carry the branch's
        settings over its parent's state."""
        return bool(self.upcoming)

    def hand_over(self) -> None:
        """At a branch epoch: the state so far (a checkpoint's parts) into a learner, replay
        and env built from the next settings. After the last, the replayed epochs are checked
        against the parent's metrics.csv, and the branch's first checkpoint is written."""
        config, epoch = self.upcoming.pop(0)
        state = checkpoint_state(self.current, self.loop, self.learner, self.replay, self.env)
        self.learner = self.replay = self.env = None  # the parent's replay freed first
        self.learner, self.replay, self.env = build_parts(config)
        self.current = config
        settings = learner_settings(self.learner)  # the branch's hyperparameters win
        try:
            restore_checkpoint(state, self.learner, self.replay, self.env, self.run_dir)
            apply_learner_settings(self.learner, settings)
        except CheckpointError as error:
            raise BranchFailed(
                f"branch: the state at epoch {epoch} does not fit: {error}"
            ) from None
        if self.replaying:
            return
        if config.branch_seed is not None:  # a placebo: other minibatches and noise from here
            seed_everything(config.branch_seed)
        difference = first_difference(Path(config.branch), self.run_dir, epoch)
        if difference is not None:
            raise BranchFailed(
                f"branch: the replay of {config.branch} differs from it at {difference}; it "
                "was made by other code or settings, so this would be no counterfactual of it"
            )
        self.save_checkpoint()

    def save_checkpoint(self) -> None:
        """Write the checkpoint, after closing the recording's segment up to it."""
        if self.logger is not None:
            self.logger.end_segment()
        loop = self.loop
        save_checkpoint(self.run_dir, self.config, loop, self.learner, self.replay, self.env)
        self.checkpoint_epoch, self.checkpointed = loop.epoch, time.monotonic()
        if not self.committed:
            self.commit()

    def epoch(self, epoch: int) -> None:
        """Run epoch ``epoch``, log it, and checkpoint when it is due."""
        if self.upcoming and epoch == self.upcoming[0][1]:
            self.hand_over()
        config, loop, logger = self.config, self.loop, self.logger
        if epoch in config.snapshot_epochs:
            save_snapshot(self.run_dir, epoch, self.learner)
        self.at_boundary = False
        algo = self.current.algo
        trajectory, figures, losses = run_epoch(
            epoch,
            self.env,
            self.learner,
            self.replay,
            warmup_epochs=algo.warmup_epochs,
            updates_per_epoch=algo.updates_per_epoch,
            backward_rows=algo.ber.backward_rows,
        )
        loop.env_steps += figures.pop("env_steps")
        episodes = parse_successes(figures[SUCCESSES_COLUMN])
        before = paper_episode(epoch, config.task.num_envs)
        reached = loop.episodes_to_90
        loop.window, loop.episodes_to_90 = extend_window(loop.window, episodes, before, reached)
        if reached is None and loop.episodes_to_90 is not None:
            loop.epochs_to_90, loop.env_steps_to_90 = epoch, loop.env_steps
        success_mean = float(np.mean(loop.window))
        tested = self._periodic_test(epoch)
        self.replay.end_epoch(loop.window)
        loop.epoch, loop.wall_s = epoch + 1, time.perf_counter() - self.started
        self.at_boundary = True
        logger.log_epoch(
            {
                "epoch": epoch,
                "episodes": _episodes(epoch, config.task.num_envs),
                "env_steps": loop.env_steps,
                "return": figures.pop("return"),
                "success": figures.pop("success"),
                "success_mean50": success_mean,
                "wall_s": loop.wall_s,
                **losses,
                **figures,
                **tested,
            }
        )
        if epoch % config.rerun.episode_every == 0 or epoch == config.epochs - 1:
            log_episode(logger, epoch, trajectory, self.env)
        due = time.monotonic() - self.checkpointed >= 60 * config.checkpoint_minutes
        if not self.replaying and (due or loop.epoch % config.checkpoint_every == 0):
            self.save_checkpoint()

    def _periodic_test(self, epoch: int) -> dict[str, float]:
        """``test_success`` of a greedy test after every ``eval_every``-th epoch (NaN between
        tests; no column without ``eval_every``), in one test env kept for the run."""
        every, episodes = self.config.eval_every, self.config.eval_episodes
        if not every:
            return {}
        if (epoch + 1) % every and epoch + 1 != self.config.epochs:
            return {"test_success": float("nan")}
        if self.test_env is None:
            self.test_env = test_env(self.config, episodes)
        figures = greedy_test(self.config, self.learner, episodes, self.test_env)
        return {"test_success": figures["eval_success"]}

    def failed(self, error: BaseException) -> BaseException:
        """What to raise for ``error``: the run's own kinds of failure, or ``error`` itself
        (a bug, or a stop) after a checkpoint where the state allows one. Then the log is
        closed, and a resumed run that still has no checkpoint of its own is rolled back
        (:meth:`RunLogger.discard`)."""
        # a bug's state, between epochs, is worth keeping; a NaN's is not
        boundary = self.at_boundary and not self.replaying
        if is_bug(error) and boundary and self.checkpoint_epoch != self.loop.epoch:
            try:
                self.save_checkpoint()
            except Exception:  # the bug's own traceback matters more
                pass
        if self.logger is not None:
            if self.committed:
                self.logger.close()
            else:
                self.logger.discard()
        algo, task = self.config.algo, self.config.task
        sizes = (
            f"algo.buffer_size={algo.buffer_size}, algo.batch_size={algo.batch_size}, "
            f"task.num_envs={task.num_envs}"
        )
        return run_failure(error, self.loop.epoch, sizes, self.committed, self._last_checkpoint())

    def _last_checkpoint(self) -> str:
        if self.checkpoint_epoch is None:
            return "no checkpoint yet"
        path = self.run_dir / CHECKPOINT_NAME
        return f"the last checkpoint, {path}, is at epoch {self.checkpoint_epoch}"


def _episodes(epoch: int | None, num_envs: int) -> int | None:
    """The forward episodes run by the end of epoch ``epoch`` (counted from 0)."""
    return None if epoch is None else paper_episode(epoch + 1, num_envs)
