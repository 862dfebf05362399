"""Train one run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>.

Hydra composes ``conf/`` into a typed config (``ber_torchrl/config.py``); outputs go to the
Hydra run directory: config.yaml (the typed config), metrics.csv, summary.json, run.rrd and
checkpoint.pt.
``resume=<run dir>`` continues a stopped run there; ``resume=auto`` continues the run in the
job's own directory if it has a checkpoint and skips it if it finished (resumed sweeps).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from ber_torchrl.config import Config, ConfigError, register_configs, validate


def _run_dir(resume: str | None, default: str) -> str:
    """hydra.run.dir: the run named by resume=<dir>, else ``default``. A resume=<dir> without
    a checkpoint is refused here, before Hydra creates the directory, so it leaves nothing."""
    if resume in (None, "auto"):
        return default
    if not (Path(resume) / "checkpoint.pt").is_file():
        print(f"error: resume: {resume} holds no checkpoint.pt to resume from", file=sys.stderr)
        sys.exit(2)
    return resume


register_configs()
OmegaConf.register_new_resolver("run_dir", _run_dir)
RUN_FILES = ("metrics.csv", "summary.json", "checkpoint.pt")


class RunDirError(RuntimeError):
    """The run directory holds a run the command would clobber."""


def _plan(run_dir: Path, config: Config) -> str:
    """'fresh', 'resume' or 'finished', from the directory's contents and the resume flag."""
    finished = (run_dir / "summary.json").is_file()
    started = any((run_dir / name).exists() for name in RUN_FILES)
    if config.resume is None:
        if started and not config.overwrite:
            kind = "finished" if finished else "stopped"
            raise RunDirError(
                f"{run_dir} already holds a {kind} run; pass resume=auto to continue it or "
                "overwrite=true to start afresh"
            )
        return "fresh"
    if finished:
        return "finished"
    if config.resume == "auto":
        return "resume" if (run_dir / "checkpoint.pt").is_file() else "fresh"
    return "resume"


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        config = validate(cfg)
        plan = _plan(run_dir, config)
    except (ConfigError, RunDirError) as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    if plan == "finished":
        print(f"{run_dir}: finished already, nothing to do")
        return json.loads((run_dir / "summary.json").read_text())
    from ber_torchrl.checkpoint import CheckpointError  # torch loads only for valid configs
    from ber_torchrl.training import NumericsError, train

    run_name = f"{config.task.name}-{config.algo.name}-seed{config.seed}"
    try:
        if plan == "resume":
            from ber_torchrl.checkpoint import read_checkpoint

            read_checkpoint(run_dir, config)  # fail before touching the directory
        elif config.overwrite:
            for stale in [*(run_dir / n for n in RUN_FILES), *run_dir.glob("run*.rrd")]:
                stale.unlink(missing_ok=True)
        return train(config, run_dir, run_name, resume=plan == "resume")
    except CheckpointError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except NumericsError as error:
        print(f"error: {error}; the last checkpoint is in {run_dir}", file=sys.stderr)
        sys.exit(3)


if __name__ == "__main__":
    main()
