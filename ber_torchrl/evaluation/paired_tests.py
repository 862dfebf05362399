"""Exact paired tests over seeds, and Holm's correction for a family of them: for studies whose
arms run on the same seeds, so that seed s of one arm and seed s of another form a pair
(issue 36's pre-registered study). ``evaluation/statistics.py`` tests controllers on
(seed, target) pairs by Monte Carlo sign flips; these enumerate every sign, for the few
seeds of a study.

- :func:`sign_flip_test`: a zero mean difference. Under the null the two runs of a pair are
  exchangeable, so each difference is as likely + as −, and all 2ⁿ sign vectors are equally
  likely (Fisher's randomisation test of Darwin's paired plants, "The Design of
  Experiments", 1935, Ch. III).
- :func:`wilcoxon_signed_rank`: the same test on the signed ranks of the differences
  (Wilcoxon 1945), for endpoints where a run may never reach the level (``np.inf``): only
  the order of the differences' sizes counts.
- :func:`holm`: Holm's (1979) step-down adjusted p-values.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ber_torchrl.evaluation.seed_statistics import midranks

#: The most pairs an exact test enumerates (2²⁴ sign vectors, a tenth of a second here).
MAX_PAIRS = 24
_BLOCK = 16  # the signs of this many pairs are enumerated at once, as one array


def sign_flip_test(differences: Sequence[float]) -> float:
    """The exact two-sided p-value of a zero mean paired difference: the share of the 2ⁿ
    sign vectors whose signed sum is at least as far from 0 as the observed (which is one of
    them, so p ≥ 2/2ⁿ: 3 pairs can never give p < 0.25)."""
    differences = np.asarray(differences, dtype=float)
    n = len(differences)
    if not 0 < n <= MAX_PAIRS:
        raise ValueError(f"need 1 to {MAX_PAIRS} pairs, got {n}")
    if not np.isfinite(differences).all():
        raise ValueError("differences must be finite (wilcoxon_signed_rank ranks infinities)")
    observed = abs(differences.sum()) - 1e-9 * np.abs(differences).sum()  # rounding of sums
    block = min(n, _BLOCK)
    inner = _signs(block) @ differences[:block]
    outer = _signs(n - block) @ differences[block:]
    extreme = sum(np.count_nonzero(np.abs(inner + total) >= observed) for total in outer)
    return extreme / 2**n


def _signs(n: int) -> np.ndarray:
    """Every vector of n signs ±1, one a row [2ⁿ, n] (one empty row for n = 0)."""
    bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
    return 1.0 - 2.0 * bits


def wilcoxon_signed_rank(first: Sequence[float], second: Sequence[float]) -> tuple[float, float]:
    """W⁺ (the sum of the ranks of |x − y| over the pairs where x > y) and its exact two-sided
    p-value, the :func:`sign_flip_test` of the signed ranks. Pairs that tie (x = y, also both
    ``np.inf``) are dropped, as in Wilcoxon's test and scipy's default; tied sizes share their
    midrank, and the test stays exact with them. p = 1 where every pair ties."""
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if first.ndim != 1 or first.shape != second.shape:
        raise ValueError("paired: two sequences of the same length")
    differ = first != second
    differences = first[differ] - second[differ]  # ±inf where only one run reached the level
    if not len(differences):
        return 0.0, 1.0
    ranks = midranks(np.abs(differences))
    return float(ranks[differences > 0].sum()), sign_flip_test(np.sign(differences) * ranks)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's adjusted p-values, in the order given: the i-th smallest of m times m − i + 1,
    raised to the largest before it, at most 1. Rejecting every hypothesis whose adjusted p
    is ≤ α keeps the chance of any false rejection ≤ α, whatever the tests' dependence, and
    rejects all that Bonferroni's m·p would (Holm 1979, "A simple sequentially rejective
    multiple test procedure")."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p, kind="stable")
    stepped = np.maximum.accumulate(p[order] * (len(p) - np.arange(len(p))))
    adjusted = np.empty(len(p))
    adjusted[order] = np.minimum(stepped, 1.0)
    return adjusted.tolist()
