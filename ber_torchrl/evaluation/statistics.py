"""Statistics for Table I: how sure the success rates are, and whether BER differs from a
baseline on the same test targets.

- A success rate over n test episodes (targets × seeds) gets Wilson's 95 % score interval,
  which stays inside [0, 1] and is sound near 0 and 100 %, where Table I's rates sit.
- Two controllers tried on the same (seed, target) pairs are compared pair by pair: success
  with McNemar's exact test (only the discordant pairs carry information; under the null
  each is equally likely either way, a fair binomial), velocity with a paired sign-flip
  permutation test of the mean difference.
"""

from __future__ import annotations

import math

import numpy as np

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
                "95 % interval (%)": f"{100 * low:.1f} - {100 * high:.1f}",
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
