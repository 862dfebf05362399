"""Train one run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>.

Hydra composes ``conf/`` into a typed config (``ber_torchrl/config/``). Every job of the
command line is checked before Hydra makes any directory (``ber_torchrl/command_line.py``),
and a run owns its directory for its lifetime (``ber_torchrl/run_directory.py``). Outputs go
to the Hydra run directory: config.yaml (the typed config), metrics.csv, summary.json,
run.rrd and checkpoint.pt. ``resume=<run dir>`` continues a stopped run there with its own
config.yaml; ``resume=auto`` continues the run in the job's own directory if it has a
checkpoint and skips it if it finished (resumed sweeps). Exit codes: ``launch.Exit``.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import traceback
from pathlib import Path

import hydra
from hydra._internal.utils import get_args_parser
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from ber_torchrl import launch
from ber_torchrl.config import ConfigError, register_configs
from ber_torchrl.launch import Exit
from ber_torchrl.origin import pin_dispatch
from ber_torchrl.run_directory import (
    LOCK_NAME,
    SUMMARY_NAME,
    RunDirInUse,
    RunLock,
    check_not_in_use,
    clear_run_files,
    is_write_failure,
)
from ber_torchrl.saved_config import GROUPS, load_saved


def _run_dir(resume: str | None, default: str) -> str:
    """hydra.run.dir: the run named by resume=<dir>, else ``default``."""
    return default if resume in (None, "auto") else resume


register_configs()
OmegaConf.register_new_resolver("run_dir", _run_dir)


def _with_run_groups(argv: list[str]) -> list[str]:
    """``resume=<dir>`` (or ``branch=<dir>``) alone composes that run's own algo and task
    groups (from its config.yaml), so that overrides of their keys given with it compose; its
    task from the ``--config-dir`` it was made with, unless the command line names a folder."""
    args, _ = get_args_parser().parse_known_args(argv[1:])
    try:
        overrides = OverridesParser.create().parse_overrides(args.overrides)
    except HydraException:
        return argv  # the command-line check names the bad override
    runs = [(o.key_or_group, Path(str(o.value()))) for o in overrides]
    runs = [(key, run) for key, run in runs if key in ("resume", "branch")]
    found = next(((k, r) for k, r in reversed(runs) if (r / "config.yaml").is_file()), None)
    if found is None:
        return argv
    key, run = found
    try:
        names = load_saved(run / "config.yaml")
    except ConfigError:
        return argv  # the command-line check names the damaged file
    given = {o.key_or_group for o in overrides}
    chosen = {g: OmegaConf.select(names, f"{g}.name", default=None) for g in GROUPS}
    groups = [f"{g}={name}" for g, name in chosen.items() if g not in given and name]
    end = len(argv) - argv[::-1].index(args.overrides[-1])  # after the overrides, not a flag's
    argv = [*argv[:end], *groups, *argv[end:]]
    if args.config_dir is not None or "hydra.searchpath" in given:
        return argv
    from ber_torchrl.command_line import CONF_DIR

    return argv + launch.saved_config_dir(key, run, names, CONF_DIR)


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    hydra_config = HydraConfig.get()
    run_dir = Path(hydra_config.runtime.output_dir)
    lock = RunLock(run_dir)
    try:
        try:
            lock.acquire()  # before anything is read or written
        except RunDirInUse as error:
            launch.fail(str(error), Exit.IN_USE)
        except OSError as error:
            if not is_write_failure(error):
                raise
            launch.fail(
                f"could not write {lock.path}: {error.strerror}; nothing was written",
                Exit.WRITE_FAILED,
            )
        if lock.took_over:
            print(f"note: {run_dir} was locked by {lock.took_over}, no longer running; taken over")
        try:
            config_dir = launch.task_config_dir(hydra_config)
            plan = launch.prepare(cfg, hydra_config.overrides.task, run_dir, config_dir)
        except ConfigError as error:
            launch.fail(str(error), getattr(error, "exit_code", Exit.BAD_INPUT))
        _release_interrupt()
        if plan.plan == "finished":
            summary = json.loads((run_dir / SUMMARY_NAME).read_text())
            _ignore_stops(hydra_config.mode == RunMode.MULTIRUN)
            print(f"{run_dir}: finished already, nothing to do ({launch.describe(plan.config)})")
            return summary
        return _train(plan, sweep=hydra_config.mode == RunMode.MULTIRUN)
    finally:
        lock.release()
        _remove_if_made_and_empty()


def _train(plan: launch.Launch, sweep: bool) -> dict:
    try:
        pin_dispatch(plan.config.reproducible)  # before torch loads
    except ConfigError as error:
        launch.fail(str(error))
    from ber_torchrl.checkpoint import CheckpointError  # torch loads here
    from ber_torchrl.failures import BranchFailed, NumericsError, OutOfMemory, WriteFailed
    from ber_torchrl.training import train

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines break the bar
    config, run_dir = plan.config, plan.run_dir
    resumed = plan.plan == "resume"
    if plan.plan == "restart":
        removed, kept = clear_run_files(run_dir)
        why = "overwrite=true" if config.overwrite else "it had no checkpoint to resume"
        also = f"; kept {', '.join(kept)} (not the run's)" if kept else ""
        print(f"note: {why}: removed the earlier run's {', '.join(removed)} from {run_dir}{also}")
    run_name = f"{config.task.name}-{config.algo.name}-seed{config.seed}"
    try:
        result = train(
            config,
            run_dir,
            run_name,
            resume=resumed,
            bar=False if sweep else None,
            starting=lambda epoch: print(launch.start_line(config, run_dir, epoch), flush=True),
        )
    except (CheckpointError, ConfigError) as error:  # ConfigError: an env its task cannot build
        launch.fail(str(error))
    except NumericsError as error:
        launch.fail(f"{error}; {' '.join(getattr(error, '__notes__', []))}", Exit.NON_FINITE)
    except WriteFailed as error:
        launch.fail(str(error), Exit.WRITE_FAILED)
    except OutOfMemory as error:
        launch.fail(str(error), Exit.OUT_OF_MEMORY)
    except BranchFailed as error:
        launch.fail(str(error), Exit.BRANCH_FAILED)
    except Exception as error:  # a bug: its traceback, then what is on disk
        traceback.print_exc()
        notes = "".join(f"; {note}" for note in getattr(error, "__notes__", []))
        launch.fail(
            f"unexpected {type(error).__name__} in the run (a bug: please report it with the "
            f"traceback above){notes}",
            Exit.BUG,
        )
    if "stopped_at_epoch" in result:
        print(
            launch.stop_line(result["stopped_at_epoch"], run_dir, result["replaying"]), flush=True
        )
        sys.exit(128 + result["signal"])
    _ignore_stops(sweep)  # before the line: a stop after it finds the run whole
    print(launch.end_line(result, run_dir), flush=True)
    return result


#: The stop signals (SIGINT, SIGTERM) that came during start-up, in order.
_stops: list[int] = []


def _hold_stop(number: int, frame: object) -> None:
    _stops.append(number)


def _raise_stop(number: int, frame: object) -> None:
    _stops.append(number)
    raise KeyboardInterrupt


def _release_interrupt() -> None:
    """Ctrl-C (and SIGTERM, where it was held) acts again, and one that came while it was held
    is raised now. Held while Hydra and OmegaConf build the config, whose code can turn a
    KeyboardInterrupt into an error of its own (an ``UnboundLocalError`` in a ``finally``,
    exit code 1)."""
    signal.signal(signal.SIGINT, _raise_stop)
    if signal.getsignal(signal.SIGTERM) is _hold_stop:
        signal.signal(signal.SIGTERM, _raise_stop)
    if _stops:
        raise KeyboardInterrupt


def _ignore_stops(sweep: bool) -> None:
    """Once a run has said ``done:`` (or finished already) its files are whole: a stop that
    comes as the process ends changes nothing, so it exits 0, not as a stopped run. A sweep's
    stops are its launcher's."""
    if not sweep:
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)


def _remove_if_made_and_empty() -> bool:
    """Take away the run directory Hydra made for this run if nothing was written into it
    (a lock file no process holds, left by a Ctrl-C as the lock was taken, is nothing)."""
    made = launch.NewRunDir.path
    if made is None or not made.is_dir():
        return True
    if [p.name for p in made.iterdir()] == [LOCK_NAME]:
        try:
            check_not_in_use(made)
        except RunDirInUse:
            return False
        (made / LOCK_NAME).unlink(missing_ok=True)
    if not any(made.iterdir()):
        made.rmdir()
    return not made.exists()


if __name__ == "__main__":
    from ber_torchrl.command_line import check_command_line

    if not {"-m", "--multirun"} & set(sys.argv):  # a sweep's stops must reach its launcher
        signal.signal(signal.SIGINT, _hold_stop)
        signal.signal(signal.SIGTERM, _hold_stop)
    try:
        try:
            sys.argv = _with_run_groups(sys.argv)
            check_command_line(sys.argv[1:])
        except ConfigError as error:
            launch.fail(str(error), getattr(error, "exit_code", Exit.BAD_INPUT))
        main()
    except KeyboardInterrupt:  # outside the loop, which stops at an epoch's end instead
        if _remove_if_made_and_empty():
            print("stopped during start-up; nothing was written", file=sys.stderr)
        else:
            print(f"stopped; {launch.NewRunDir.path} keeps what was written", file=sys.stderr)
        sys.exit(128 + (_stops[-1] if _stops else signal.SIGINT))
