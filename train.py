"""Train one run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>.

Hydra composes ``conf/`` into a typed config (``ber_torchrl/config.py``); outputs go to the
Hydra run directory: metrics.csv, summary.json, run.rrd and the resolved config.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from ber_torchrl.config import ConfigError, register_configs, validate

register_configs()


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    try:
        config = validate(cfg)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    from ber_torchrl.training import train  # torch loads only for valid configs

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    run_name = f"{config.task.name}-{config.algo.name}-seed{config.seed}"
    return train(config, run_dir, run_name)


if __name__ == "__main__":
    main()
