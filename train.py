"""Train one run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>.

Hydra composes ``conf/`` into a typed config (``ber_torchrl/config.py``), checked before
anything is made (``ber_torchrl/launch.py``); outputs go to the Hydra run directory:
config.yaml (the typed config), metrics.csv, summary.json, run.rrd and checkpoint.pt.
``resume=<run dir>`` continues a stopped run there with its own config.yaml; ``resume=auto``
continues the run in the job's own directory if it has a checkpoint and skips it if it
finished (resumed sweeps). Exit codes: 0 done, 2 bad input, 3 non-finite numbers, 130/143
stopped by SIGINT/SIGTERM (checkpointed).
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from ber_torchrl import launch
from ber_torchrl.config import ConfigError, register_configs


def _run_dir(resume: str | None, default: str) -> str:
    """hydra.run.dir: the run named by resume=<dir>, else ``default``."""
    return default if resume in (None, "auto") else resume


register_configs()
OmegaConf.register_new_resolver("run_dir", _run_dir)


def _with_run_groups(argv: list[str]) -> list[str]:
    """``resume=<dir>`` alone composes the run's own algo and task groups (from its
    config.yaml), so that overrides of their keys given with it compose too."""
    resume = [a.split("=", 1)[1] for a in argv if a.startswith("resume=")]
    saved = Path(resume[-1]) / "config.yaml" if resume else None
    if saved is None or not saved.is_file():
        return argv
    names = OmegaConf.load(saved)
    given = {a.split("=", 1)[0] for a in argv}
    return argv + [f"{g}={names[g].name}" for g in launch.GROUPS if g not in given]


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    hydra_config = HydraConfig.get()
    run_dir = Path(hydra_config.runtime.output_dir)
    try:
        plan = launch.prepare(cfg, hydra_config.overrides.task, run_dir)
    except ConfigError as error:
        launch.fail(str(error))
    config = plan.config
    if plan.plan == "finished":
        summary = json.loads((run_dir / "summary.json").read_text())
        print(f"{run_dir}: finished already, nothing to do ({launch.describe(config)})")
        return summary
    return _train(plan, sweep=hydra_config.mode == RunMode.MULTIRUN)


def _train(plan: launch.Launch, sweep: bool) -> dict:
    from ber_torchrl.checkpoint import CheckpointError, read_checkpoint  # torch loads here
    from ber_torchrl.training import NumericsError, train

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines break the bar
    config, run_dir = plan.config, plan.run_dir
    from_epoch = 0
    try:
        if plan.plan == "resume":
            from_epoch = read_checkpoint(run_dir, config)["loop"]["epoch"]
            (run_dir / "summary.json").unlink(missing_ok=True)  # a finished run extended
        elif plan.plan == "restart":
            removed = launch.clear_run_files(run_dir)
            why = "overwrite=true" if config.overwrite else "it had no checkpoint to resume"
            print(f"note: {why}: removed the earlier run's {', '.join(removed)} from {run_dir}")
        print(launch.start_line(config, run_dir, from_epoch), flush=True)
        run_name = f"{config.task.name}-{config.algo.name}-seed{config.seed}"
        result = train(
            config, run_dir, run_name, resume=plan.plan == "resume", bar=False if sweep else None
        )
    except CheckpointError as error:
        launch.fail(str(error))
    except NumericsError as error:
        where = run_dir / "checkpoint.pt"
        last = f"the last checkpoint is {where}" if where.is_file() else "no checkpoint yet"
        launch.fail(f"{error}; {last}", code=3)
    if "stopped_at_epoch" in result:
        print(launch.stop_line(result["stopped_at_epoch"], run_dir), flush=True)
        sys.exit(128 + result["signal"])
    print(launch.end_line(result, run_dir), flush=True)
    return result


if __name__ == "__main__":
    try:
        sys.argv = _with_run_groups(sys.argv)
        main()
    except KeyboardInterrupt:  # outside the loop, which stops at an epoch's end instead
        made = launch.CheckFirst.new_run_dir
        if made is not None and made.is_dir() and not any(made.iterdir()):
            made.rmdir()
        if made is None or not made.exists():
            print("stopped during start-up; nothing was written", file=sys.stderr)
        else:
            print(f"stopped; {made} keeps what was written", file=sys.stderr)
        sys.exit(130)
