"""Schedules of P_{t,b}, the probability of drawing a transition from R_b (paper Sec. II-B).

A schedule maps an epoch index i to a probability in [0, 1]. Epochs are counted from 1
as in Algorithm 1 (``for epoch = 1 → M``); epoch 0 is accepted and gives the start value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass


def _check_probability(key: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:  # also rejects NaN
        raise ValueError(f"schedule key {key!r} must be a probability in [0, 1], got {value}")


def _check_non_negative(key: str, value: float) -> None:
    if not value >= 0:
        raise ValueError(f"schedule key {key!r} must be >= 0, got {value}")


def _check_epoch(epoch: int) -> None:
    if epoch < 0:
        raise ValueError(f"epoch must be >= 0, got {epoch}")


@dataclass(frozen=True)
class ExponentialDecay:
    """P_{t,b} = p0·exp(−rate·i) for i ≤ horizon, else 0 (Sec. III-C: 0.5, 0.002, 2500)."""

    p0: float = 0.5
    rate: float = 0.002
    horizon: int = 2500

    def __post_init__(self) -> None:
        _check_probability("p0", self.p0)
        _check_non_negative("rate", self.rate)
        _check_non_negative("horizon", self.horizon)

    def __call__(self, epoch: int) -> float:
        _check_epoch(epoch)
        return self.p0 * math.exp(-self.rate * epoch) if epoch <= self.horizon else 0.0


@dataclass(frozen=True)
class Step:
    """P_{t,b} = p0 for i ≤ horizon, else 0 (Sec. II-C bit-flip ablation: 1 for 1,000 epochs)."""

    p0: float = 1.0
    horizon: int = 1000

    def __post_init__(self) -> None:
        _check_probability("p0", self.p0)
        _check_non_negative("horizon", self.horizon)

    def __call__(self, epoch: int) -> float:
        _check_epoch(epoch)
        return self.p0 if epoch <= self.horizon else 0.0


@dataclass(frozen=True)
class Constant:
    """P_{t,b} = p at every epoch."""

    p: float = 0.5

    def __post_init__(self) -> None:
        _check_probability("p", self.p)

    def __call__(self, epoch: int) -> float:
        _check_epoch(epoch)
        return self.p


@dataclass(frozen=True)
class Linear:
    """P_{t,b} moves linearly from p0 at epoch 0 to p_end at ``horizon``, then stays."""

    p0: float = 0.5
    p_end: float = 0.0
    horizon: int = 2500

    def __post_init__(self) -> None:
        _check_probability("p0", self.p0)
        _check_probability("p_end", self.p_end)
        _check_non_negative("horizon", self.horizon)

    def __call__(self, epoch: int) -> float:
        _check_epoch(epoch)
        if epoch >= self.horizon:
            return self.p_end
        return self.p0 + (self.p_end - self.p0) * epoch / self.horizon


Schedule = Callable[[int], float]

SCHEDULES: dict[str, type] = {
    "exponential": ExponentialDecay,
    "step": Step,
    "constant": Constant,
    "linear": Linear,
}


def make_schedule(name: str, **kwargs: float) -> Schedule:
    """The schedule called ``name`` (a key of :data:`SCHEDULES`) built from ``kwargs``."""
    if name not in SCHEDULES:
        raise ValueError(f"unknown schedule name {name!r}; expected one of {sorted(SCHEDULES)}")
    cls = SCHEDULES[name]
    fields = {field.name for field in dataclasses.fields(cls)}
    unknown = sorted(set(kwargs) - fields)
    if unknown:
        raise ValueError(
            f"unknown key(s) {unknown} for schedule {name!r}; expected some of {sorted(fields)}"
        )
    return cls(**kwargs)
