"""Package exports that load on first use (PEP 562).

A package's ``__init__`` that imported its modules eagerly would load torch for anyone who
imports a torch-free module inside it: the config reads the robot's and the task's defaults
from ``envs.physics.params`` and ``envs.snake_task`` before torch is needed, so that
``train.py`` answers a bad command line in Hydra's own start-up time.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` whose ``exports`` map each public name
    to the module defining it."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        namespace[name] = value  # later lookups skip this function
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
