"""Statistics over seeds: what a study of a few training runs per algorithm can say about
the algorithms, not only about the controllers it trained (Agarwal et al. 2021, "Deep RL at
the edge of the statistical precipice").

- :func:`sample_sd`: the spread of a figure over seeds, ddof = 1 (every "± SD" of the tables);
- :func:`iqm`: the interquartile mean, the mean of the middle half of the seeds;
- :func:`stratified_bootstrap`: a percentile interval for any statistic of groups of seeds,
  each group (an algorithm) resampled with replacement within itself;
- :func:`mann_whitney`: the exact two-sided Mann-Whitney U test of two small groups;
- rliable's aggregates over tasks (Agarwal et al. 2021, Sec. 4; the ``rliable`` package no
  longer imports): :func:`probability_of_improvement`, :func:`performance_profile` and
  :func:`optimality_gap`, each with its stratified bootstrap interval.

A level a run never reached (episodes to 90 %) is ``np.inf``: ranked last by the test, and
cut off by the IQM while no more than a quarter of the seeds lack it.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

#: Bootstrap resamples and generator seed of every interval in the tables.
N_BOOT = 10_000
BOOT_SEED = 0

#: One algorithm's scores for the aggregates: per task, one score per run (seed).
TaskScores = Sequence[Sequence[float]]
#: An aggregate and its percentile bootstrap interval (low, high).
Estimate = tuple[float, tuple[float, float]]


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
    ranks = midranks(pooled)
    offset = n1 * (n1 + 1) / 2  # U = rank sum − n₁(n₁ + 1)/2
    observed = ranks[:n1].sum() - offset
    centre = n1 * (n - n1) / 2
    sums = np.array([ranks[list(split)].sum() for split in itertools.combinations(range(n), n1)])
    extreme = np.abs(sums - offset - centre) >= abs(observed - centre) - 1e-9
    return float(observed), float(extreme.mean())


def midranks(values: np.ndarray) -> np.ndarray:
    """Ranks from 1, tied values sharing the mean of their ranks (``np.inf`` ties with itself)."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(1, len(values) + 1)
    for value in np.unique(values):
        tied = values == value
        ranks[tied] = ranks[tied].mean()
    return ranks


def probability_of_improvement(first: TaskScores, second: TaskScores, **bootstrap) -> Estimate:
    """P(X > Y) of ``first`` (X) over ``second`` (Y), rliable's probability of improvement
    (Agarwal et al. 2021, Sec. 4.3): per task, the share of the pairs (a run of X, a run of Y)
    that X wins, a tie counting 1/2 (Mann-Whitney's U over n·m), averaged over the tasks. It
    says how often X beats Y, not by how much, so it needs no common scale across tasks. A
    higher score wins; give ``-episodes`` where fewer is better (``-np.inf``, never reached,
    ties with itself). ``bootstrap``: :func:`stratified_bootstrap`'s options, each task's runs
    of each algorithm resampled within themselves."""
    return _over_tasks(_improvement, first, second, **bootstrap)


def performance_profile(
    scores: TaskScores, thresholds: Sequence[float], **bootstrap
) -> list[Estimate]:
    """Per threshold τ, the fraction of runs whose score is above τ (strictly), per task and
    averaged over tasks: rliable's run-score distribution (Sec. 4.2), which shows the whole
    spread of the runs where a mean would hide a few failures. Every τ's interval comes from
    the same resamples (one generator seed), as rliable draws one band."""
    return [
        _over_tasks(functools.partial(_above, tau=float(tau)), scores, **bootstrap)
        for tau in thresholds
    ]


def optimality_gap(scores: TaskScores, gamma: float = 1.0, **bootstrap) -> Estimate:
    """How far the runs fall short of the target score γ: the mean of max(γ − score, 0), per
    task and averaged over tasks (Sec. 4.3). A run above γ counts as at it, so it cannot make
    up for another's failure; lower is better. For a success rate and γ = 1 it is 1 − the
    mean."""
    return _over_tasks(functools.partial(_gap, gamma=gamma), scores, **bootstrap)


def _improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    x, y = np.moveaxis(x, axis, -1)[..., :, None], np.moveaxis(y, axis, -1)[..., None, :]
    return ((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1))


def _above(x: np.ndarray, axis: int = -1, tau: float = 0.0) -> np.ndarray:
    return np.mean(x > tau, axis=axis)


def _gap(x: np.ndarray, axis: int = -1, gamma: float = 1.0) -> np.ndarray:
    return np.mean(np.maximum(gamma - x, 0.0), axis=axis)


def _over_tasks(
    statistic: Callable[..., np.ndarray], *algorithms: TaskScores, **bootstrap
) -> Estimate:
    """``statistic`` of each algorithm's runs on one task (reducing ``axis``), averaged over
    the tasks, each weighing the same (rliable pools the runs, the same where every task has
    as many), and its interval by :func:`stratified_bootstrap` with every (algorithm, task)
    group of runs as a stratum: the runs of a task are never mixed with another's, nor one
    algorithm's with another's (Sec. 4.1)."""
    tasks = len(algorithms[0])
    groups = [np.asarray(runs, dtype=float) for algorithm in algorithms for runs in algorithm]
    if any(len(algorithm) != tasks for algorithm in algorithms):
        raise ValueError("every algorithm needs scores on the same tasks")
    if tasks == 0 or any(group.ndim != 1 for group in groups):
        raise ValueError("scores go per task: one sequence of runs per task, at least one task")

    def mean_over_tasks(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        per_task = [statistic(*samples[task::tasks], axis=axis) for task in range(tasks)]
        return np.mean(per_task, axis=0)

    interval = stratified_bootstrap(groups, mean_over_tasks, **bootstrap)
    return float(mean_over_tasks(*groups)), interval
