"""The float64 oracle, loaded by path (the suite runs with --import-mode=importlib)."""

import importlib.util
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def oracle():
    path = Path(__file__).with_name("serpentine_oracle.py")
    spec = importlib.util.spec_from_file_location("serpentine_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
