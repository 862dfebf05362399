"""Shared helpers: compose the project's Hydra config in-process, and mark the slow tests."""

from __future__ import annotations

import subprocess
from pathlib import Path
from types import CodeType, FunctionType

import pytest
from hydra import compose, initialize_config_dir

from ber_torchrl.config import Config, register_configs, validate
from ber_torchrl.training import train

ROOT = Path(__file__).resolve().parents[1]
register_configs()
#: What starts a training or another Python: a test that reaches one of them is slow.
STARTERS = (train, subprocess)


def make_config(*overrides: str) -> Config:
    """The validated config that ``python train.py <overrides>`` would run."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return validate(compose(config_name="config", overrides=list(overrides)))


@pytest.fixture(scope="session")
def config_factory():
    return make_config


def _names(code: CodeType) -> set[str]:
    """The global and attribute names that ``code`` and the functions nested in it use."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, CodeType):
            names |= _names(const)
    return names


def _starts_a_process(function, seen: set) -> bool:
    """Whether ``function``, or a function of tests/ that it names, names a starter."""
    code = getattr(function, "__code__", None)
    if not isinstance(function, FunctionType) or code in seen:
        return False
    seen.add(code)
    for name in _names(code):
        value = function.__globals__.get(name)
        if any(value is starter for starter in STARTERS):
            return True
        if str(getattr(value, "__module__", "")).startswith("tests") and _starts_a_process(
            value, seen
        ):
            return True
    return False


def pytest_collection_modifyitems(items):
    """Mark ``slow`` every test whose function or fixtures reach a training or a subprocess
    (``train``, ``tests/cli.py``'s runners, ``subprocess``): ``-m "not slow"`` leaves them out.
    The few other tests over 10 s (``--durations``) carry ``@pytest.mark.slow`` themselves."""
    for item in items:
        fixtures = getattr(item, "_fixtureinfo", None)
        defs = fixtures.name2fixturedefs.values() if fixtures else ()
        functions = [getattr(item, "function", None), *(d.func for ds in defs for d in ds)]
        seen: set = set()
        if any(_starts_a_process(f, seen) for f in functions):
            item.add_marker(pytest.mark.slow)
