"""Shared helpers: compose the project's Hydra config in-process."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from ber_torchrl.config import Config, register_configs, validate

ROOT = Path(__file__).resolve().parents[1]
register_configs()


def make_config(*overrides: str) -> Config:
    """The validated config that ``python train.py <overrides>`` would run."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return validate(compose(config_name="config", overrides=list(overrides)))


@pytest.fixture(scope="session")
def config_factory():
    return make_config
