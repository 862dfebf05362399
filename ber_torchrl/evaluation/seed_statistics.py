"""Statistics over seeds: what a study of a few training runs per algorithm can say about
the algorithms, not only about the controllers it trained (Agarwal et al. 2021, "Deep RL at
the edge of the statistical precipice").

- :func:`sample_sd`: the spread of a figure over seeds, ddof = 1 (every "± SD" of the tables);
- :func:`iqm`: the interquartile mean, the mean of the middle half of the seeds;
- :func:`stratified_bootstrap`: a percentile interval for any statistic of groups of seeds,
  each group (an algorithm) resampled with replacement within itself;
- :func:`mann_whitney`: the exact two-sided Mann-Whitney U test of two small groups.

A level a run never reached (episodes to 90 %) is ``np.inf``: ranked last by the test, and
cut off by the IQM while no more than a quarter of the seeds lack it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

#: Bootstrap resamples and generator seed of every interval in the tables.
N_BOOT = 10_000
BOOT_SEED = 0


def sample_sd(values: Sequence[float]) -> float:
    """The sample standard deviation (ddof = 1); NaN for fewer than two values."""
    values = np.asarray(values, dtype=float)
    return float(np.std(values, ddof=1)) if len(values) > 1 else math.nan


def iqm(values, axis: int = -1):
    """The interquartile mean along ``axis``: the mean of the values between the 25 % and 75 %
    quantiles of their empirical distribution. The i-th smallest of n values holds the mass
    [(i − 1)/n, i/n]; it weighs (2 × its overlap with [1/4, 3/4]), so a value that straddles a
    quartile counts in part: n = 8 averages the middle four, n = 3 gives (x₁ + 4x₂ + x₃)/6,
    n = 5 gives 0.3x₂ + 0.4x₃ + 0.3x₄. (rliable's ``scipy.stats.trim_mean(x, 0.25)`` drops
    whole values instead: the same for n divisible by 4, the plain mean for n = 3.)"""
    ordered = np.sort(np.asarray(values, dtype=float), axis=axis)
    ordered = np.moveaxis(ordered, axis, -1)
    n = ordered.shape[-1]
    # in units of 1/(4n): value i covers [4i, 4i + 4], the middle half is [n, 3n]
    starts = 4 * np.arange(n)
    overlap = np.clip(np.minimum(starts + 4, 3 * n) - np.maximum(starts, n), 0, None)
    weights = overlap / (2 * n)
    with np.errstate(invalid="ignore"):  # 0 × inf, for an unreached run outside the middle
        return np.sum(np.where(weights > 0, weights * ordered, 0.0), axis=-1)


def stratified_bootstrap(
    groups: Sequence[Sequence[float]],
    statistic: Callable[..., np.ndarray],
    n_boot: int = N_BOOT,
    confidence: float = 0.95,
    seed: int = BOOT_SEED,
) -> tuple[float, float]:
    """The percentile bootstrap interval of ``statistic(*groups)``: each group is resampled
    with replacement to its own size, independently of the others (the strata: an algorithm's
    seeds are never mixed with another's), ``n_boot`` times from a generator of ``seed``.
    ``statistic(*samples, axis=-1)`` gets one array per group, shaped [n_boot, group size],
    and reduces the last axis, as scipy's do (``np.mean``, :func:`iqm`, or a difference of two
    such). With three seeds there are only ten distinct resamples of a group, so the interval
    is coarse."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    rng = np.random.default_rng(seed)
    samples = []
    for group in groups:
        group = np.asarray(group, dtype=float)
        if len(group) == 0:
            raise ValueError("every group needs at least one seed")
        samples.append(group[rng.integers(len(group), size=(n_boot, len(group)))])
    values = np.asarray(statistic(*samples, axis=-1), dtype=float)
    if values.shape != (n_boot,):
        raise ValueError(f"statistic must reduce the last axis to {n_boot} values")
    tail = (1 - confidence) / 2
    # the empirical quantiles themselves (no interpolation, which infinities would spoil)
    low, high = np.quantile(values, (tail, 1 - tail), method="inverted_cdf")
    return float(low), float(high)


def mann_whitney(first: Sequence[float], second: Sequence[float]) -> tuple[float, float]:
    """U of ``first`` (pairs where it is larger, ties counting 1/2) and the exact two-sided
    p-value: every split of the pooled values into groups of the two sizes, with midranks for
    ties, is equally likely under the null; p is the share of splits whose U lies at least as
    far from its mean n₁n₂/2 as the observed. Exact for ties too (a permutation test of the
    rank sum); meant for the few seeds of a study (C(n₁ + n₂, n₁) splits)."""
    pooled = np.asarray([*first, *second], dtype=float)
    n1, n = len(first), len(pooled)
    if n1 == 0 or n1 == n:
        raise ValueError("both groups need at least one value")
    if math.comb(n, n1) > 2_000_000:
        raise ValueError(f"C({n}, {n1}) splits are too many to enumerate")
    ranks = _midranks(pooled)
    offset = n1 * (n1 + 1) / 2  # U = rank sum − n₁(n₁ + 1)/2
    observed = ranks[:n1].sum() - offset
    centre = n1 * (n - n1) / 2
    sums = np.array([ranks[list(split)].sum() for split in itertools.combinations(range(n), n1)])
    extreme = np.abs(sums - offset - centre) >= abs(observed - centre) - 1e-9
    return float(observed), float(extreme.mean())


def _midranks(values: np.ndarray) -> np.ndarray:
    """Ranks from 1, tied values sharing the mean of their ranks (``np.inf`` ties with itself)."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(1, len(values) + 1)
    for value in np.unique(values):
        tied = values == value
        ranks[tied] = ranks[tied].mean()
    return ranks
