"""Exact paired tests and Holm's correction against cases enumerated by hand, textbook
examples and scipy's exact tests."""

import numpy as np
import pytest

from ber_torchrl.evaluation.paired_tests import holm, sign_flip_test, wilcoxon_signed_rank


def test_sign_flip_test_of_three_pairs_by_hand():
    # the 8 signed sums of (1, 2, 4): ±7, ±5, ±3, ±1; |sum| ≥ 7 twice, ≥ 3 six times
    assert sign_flip_test([1.0, 2.0, 4.0]) == pytest.approx(2 / 8)
    assert sign_flip_test([1.0, -2.0, 4.0]) == pytest.approx(6 / 8)


def test_sign_flip_test_equals_scipys_exact_permutation_test():
    stats = pytest.importorskip("scipy.stats")
    differences = np.random.default_rng(0).normal(0.4, 1.0, size=18)  # past one block of 16
    expected = stats.permutation_test(
        (differences,), np.mean, permutation_type="samples", n_resamples=np.inf
    ).pvalue
    assert sign_flip_test(differences) == pytest.approx(expected)


def test_sign_flip_test_refuses_what_it_cannot_enumerate():
    with pytest.raises(ValueError, match="1 to 24 pairs"):
        sign_flip_test(np.ones(25))
    with pytest.raises(ValueError, match="finite"):
        sign_flip_test([1.0, np.inf])


def test_wilcoxon_of_three_pairs_by_hand():
    # differences 1, -2, 3: W+ = 1 + 3; signed ranks (1, -2, 3) sum to 2, and 6 of the 8
    # sign vectors give |sum| ≥ 2
    assert wilcoxon_signed_rank([2.0, 0.0, 4.0], [1.0, 2.0, 1.0]) == (4.0, pytest.approx(6 / 8))


def test_wilcoxon_without_ties_equals_scipys_exact_test():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(1)
    first, second = rng.normal(0.5, 1.0, 12), rng.normal(0.0, 1.0, 12)
    expected = stats.wilcoxon(first, second, method="exact").pvalue
    assert wilcoxon_signed_rank(first, second)[1] == pytest.approx(expected)


def test_wilcoxon_drops_tied_pairs_and_ranks_unreached_runs_largest():
    # pair 3 never reached by either: dropped; the pair where only one reached (±inf) ranks
    # above the finite difference: ranks 1 (−10) and 2 (+inf); the signed sums ±2 ± 1 are
    # all at least as far from 0 as the observed 1
    w_plus, p = wilcoxon_signed_rank([np.inf, 90.0, np.inf], [100.0, 100.0, np.inf])
    assert (w_plus, p) == (2.0, 1.0)


def test_holm_on_the_textbook_example():
    # four p-values (Holm-Bonferroni's standard example): 0.005 × 4, 0.01 × 3, 0.03 × 2,
    # 0.04 × 1 raised to 0.06; at α = 0.05 the first two are rejected
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])


def test_holm_caps_the_adjusted_p_at_one():
    assert holm([0.5, 0.9]) == [1.0, 1.0]
