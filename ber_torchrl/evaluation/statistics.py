"""Statistics for Table I: how sure the success rates are, and whether BER differs from a
baseline on the same test targets.

- Over seeds (the algorithm): each seed's success rate over the targets, their mean, sample
  SD and interquartile mean, and a stratified bootstrap interval over seeds
  (``evaluation.seed_statistics``), also of BER's difference from each baseline.
- Over episodes (these controllers): a success rate over n test episodes (targets × seeds)
  gets Wilson's 95 % score interval, which stays inside [0, 1] and is sound near 0 and 100 %.
  It takes the (seed, target) pairs as independent, so it speaks of the trained controllers
  on these targets, not of the algorithm: three seeds at 100, 76 and 100 % pool to a narrow
  86.5-95.4 %.
- Two controllers tried on the same (seed, target) pairs are compared pair by pair: success
  with McNemar's exact test (only the discordant pairs carry information; under the null
  each is equally likely either way, a fair binomial), velocity with a paired sign-flip
  permutation test of the mean difference. These too test the controllers, not the
  algorithms (:data:`CONTROLLER_CAVEAT`).
"""

from __future__ import annotations

import math

import numpy as np

from ber_torchrl.evaluation.seed_statistics import iqm, sample_sd, stratified_bootstrap

Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson's score interval for a binomial proportion (95 % by default)."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got {successes}/{trials}")
    rate = successes / trials
    centre = (rate + z**2 / (2 * trials)) / (1 + z**2 / trials)
    half = z / (1 + z**2 / trials) * math.sqrt(rate * (1 - rate) / trials + z**2 / (4 * trials**2))
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts."""
    discordant = only_first + only_second
    if discordant == 0:
        return 1.0
    tail = sum(math.comb(discordant, k) for k in range(min(only_first, only_second) + 1))
    return min(1.0, 2 * tail / 2**discordant)


def paired_permutation(differences: np.ndarray, rounds: int = 20_000, seed: int = 0) -> float:
    """Two-sided p-value of a zero mean paired difference: the signs of the differences are
    flipped at random ``rounds`` times (seeded); the observed pair counts as one round."""
    differences = np.asarray(differences, dtype=float)
    observed = abs(differences.mean())
    signs = np.random.default_rng(seed).choice((-1.0, 1.0), size=(rounds, len(differences)))
    extreme = np.sum(np.abs((signs * differences).mean(axis=1)) >= observed - 1e-12)
    return float((extreme + 1) / (rounds + 1))


#: Per algorithm, per seed ("" for the planner), per test target: success (0/1) and velocity.
Outcomes = dict[str, dict[object, dict[str, np.ndarray]]]

#: What every p-value of a paired test over (seed, target) pairs is, said where it is shown.
CONTROLLER_CAVEAT = (
    "These tests take the (seed, target) pairs as independent: they test these trained "
    "controllers on these targets, not the algorithms (for those, the intervals over seeds)."
)


def _ratio(a: np.ndarray, b: np.ndarray, axis: int) -> np.ndarray:
    return a.mean(axis) / b.mean(axis)


def _difference(a: np.ndarray, b: np.ndarray, axis: int) -> np.ndarray:
    return a.mean(axis) - b.mean(axis)


def _interval(low: float, high: float, scale: float = 100.0, digits: int = 1) -> str:
    return f"{scale * low:.{digits}f} - {scale * high:.{digits}f}"


def seed_rows(outcomes: Outcomes) -> list[dict]:
    """Per algorithm: each seed's test success (% of the targets), their mean, sample SD and
    IQM, and the bootstrap 95 % interval of the mean over seeds."""
    rows = []
    for algo, seeds in outcomes.items():
        rates = np.array([run["success"].mean() for run in seeds.values()])
        several = len(rates) > 1
        rows.append(
            {
                "algo": algo,
                "seeds": len(rates),
                "success per seed (%)": ", ".join(f"{100 * r:.0f}" for r in rates),
                "mean (%)": f"{100 * rates.mean():.1f}",
                "sample SD": f"{100 * sample_sd(rates):.1f}" if several else "",
                "IQM (%)": f"{100 * iqm(rates):.1f}",
                "95 % interval of the mean, over seeds (%)": (
                    _interval(*stratified_bootstrap([rates], np.mean)) if several else ""
                ),
            }
        )
    return rows


def seed_difference_rows(outcomes: Outcomes, reference: str) -> list[dict]:
    """``reference`` against each other algorithm with two seeds or more, over seeds: the
    difference of mean test success and the ratio of mean velocity, each with its stratified
    bootstrap 95 % interval (each algorithm's seeds resampled within it)."""
    per_seed = {
        algo: {
            k: np.array([run[k].mean() for run in seeds.values()]) for k in ("success", "velocity")
        }
        for algo, seeds in outcomes.items()
    }
    first = per_seed.get(reference)
    rows = []
    for algo, second in per_seed.items():
        if (
            first is None
            or algo == reference
            or min(len(first["success"]), len(second["success"])) < 2
        ):
            continue
        success = [first["success"], second["success"]]
        velocity = [first["velocity"], second["velocity"]]
        rows.append(
            {
                "comparison": f"{reference} vs {algo}",
                "success difference (points)": f"{100 * _difference(*success, axis=0):+.1f}",
                "success 95 % interval": _interval(*stratified_bootstrap(success, _difference)),
                "velocity ratio": f"{_ratio(*velocity, axis=0):.3f}",
                "velocity 95 % interval": _interval(*stratified_bootstrap(velocity, _ratio), 1, 3),
            }
        )
    return rows


def interval_rows(outcomes: Outcomes) -> list[dict]:
    """Per algorithm: test episodes, successes, the success rate and its 95 % interval."""
    rows = []
    for algo, seeds in outcomes.items():
        success = np.concatenate([run["success"] for run in seeds.values()]).astype(bool)
        low, high = wilson_interval(int(success.sum()), len(success))
        rows.append(
            {
                "algo": algo,
                "episodes": len(success),
                "successes": int(success.sum()),
                "success (%)": f"{100 * success.mean():.1f}",
                "Wilson 95 % interval, episodes pooled (%)": _interval(low, high),
            }
        )
    return rows


def paired_rows(outcomes: Outcomes, reference: str) -> list[dict]:
    """``reference`` against each other algorithm on the (seed, target) pairs both were tried
    on: success by McNemar's exact test, velocity by the paired permutation test."""
    rows = []
    for algo, seeds in outcomes.items():
        shared = sorted(set(seeds) & set(outcomes.get(reference, {})), key=str)
        if algo == reference or not shared:
            continue
        first = {
            k: np.concatenate([outcomes[reference][s][k] for s in shared]) for k in seeds[shared[0]]
        }
        second = {k: np.concatenate([seeds[s][k] for s in shared]) for k in seeds[shared[0]]}
        won, lost = first["success"].astype(bool), second["success"].astype(bool)
        faster = first["velocity"] - second["velocity"]
        only_first, only_second = int(np.sum(won & ~lost)), int(np.sum(~won & lost))
        rows.append(
            {
                "comparison": f"{reference} vs {algo}",
                "pairs": len(won),
                f"only {reference} succeeds": only_first,
                "only the baseline succeeds": only_second,
                "McNemar p": f"{mcnemar_exact(only_first, only_second):.3g}",
                "velocity ratio": f"{first['velocity'].mean() / second['velocity'].mean():.3f}",
                "permutation p (velocity)": f"{paired_permutation(faster):.3g}",
            }
        )
    return rows
