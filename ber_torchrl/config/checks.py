"""The one error a bad config raises, and the checks that raise it naming the key."""

from __future__ import annotations


class ConfigError(ValueError):
    """A user error in the config; its message names the key."""


def require(ok: bool, key: str, message: str) -> None:
    """Raise :class:`ConfigError` ``"<key>: <message>"`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key}: {message}")


def require_one_of(value: object, allowed: tuple, key: str) -> None:
    require(value in allowed, key, f"must be one of {allowed}, got {value!r}")


def require_probability(value: float | None, key: str) -> None:
    if value is not None:
        require(0.0 <= value <= 1.0, key, f"must be a probability in [0, 1], got {value}")
