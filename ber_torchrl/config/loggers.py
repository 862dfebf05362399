"""The run's keys for TorchRL's loggers: ``logger=csv|tensorboard|wandb`` (or a list of them)
and ``wandb.*``; what each logger needs installed, checked before any work.

Nothing here imports torch or the loggers' packages (``find_spec`` only looks for them).
"""

from __future__ import annotations

import difflib
import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ber_torchrl.config.checks import ConfigError, require_one_of

#: The loggers ``logger=`` names, and the package each needs beyond the project's own.
LOGGER_PACKAGES = {"csv": None, "tensorboard": "tensorboard", "wandb": "wandb"}
LOGGERS = tuple(LOGGER_PACKAGES)
#: The optional extra that installs them.
LOGGERS_EXTRA = 'pip install -e ".[loggers]"'
WANDB_MODES = ("auto", "offline", "online")


@dataclass
class WandbConfig:
    project: str = "ber_torchrl"
    # auto: WANDB_MODE if set, online with WANDB_API_KEY set, else offline (no account needed)
    mode: str = "auto"

    def __post_init__(self) -> None:
        require_one_of(self.mode, WANDB_MODES, "wandb.mode")


def logger_names(value: Any) -> list[str]:
    """``logger=``'s value as a list of logger names: one name, a list, or none (null, [])."""
    names = [] if value is None else [value] if isinstance(value, str) else list(value)
    for name in names:
        if name not in LOGGERS:
            close = difflib.get_close_matches(str(name), LOGGERS, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ConfigError(f"logger: no logger {name!r}{hint}; one of {', '.join(LOGGERS)}")
    if len(set(names)) < len(names):
        raise ConfigError(f"logger: each logger once, got {names}")
    return names


def check_logger_packages(names: Sequence[str]) -> None:
    """Each named logger's package imports; else a ``ConfigError`` naming the extra."""
    for name in names:
        package = LOGGER_PACKAGES[name]
        if package is not None and importlib.util.find_spec(package) is None:
            raise ConfigError(
                f"logger: {name} needs the {package} package, not installed here; "
                f"its extra: {LOGGERS_EXTRA}"
            )
