"""The statistics of Table I against values computed by hand and by known identities."""

import math

import numpy as np
import pytest
from scipy import stats

from ber_torchrl.evaluation.statistics import mcnemar_exact, paired_permutation, wilson_interval


def test_wilson_interval_matches_the_textbook_value():
    # 81 of 263 (Newcombe 1998, example): 0.2553 - 0.3662
    low, high = wilson_interval(81, 263)
    assert low == pytest.approx(0.2553, abs=1e-4) and high == pytest.approx(0.3662, abs=1e-4)


def test_wilson_interval_at_all_successes_stays_below_one_and_excludes_nothing_seen():
    low, high = wilson_interval(150, 150)
    assert high == 1.0 and 0.97 < low < 1.0


def test_wilson_interval_refuses_impossible_counts():
    with pytest.raises(ValueError, match="3/2"):
        wilson_interval(3, 2)


def test_mcnemar_exact_equals_a_two_sided_binomial_test_of_the_discordant_pairs():
    for first, second in ((0, 6), (3, 9), (10, 10), (1, 0)):
        expected = stats.binomtest(first, first + second, 0.5).pvalue
        assert mcnemar_exact(first, second) == pytest.approx(expected)


def test_mcnemar_without_discordant_pairs_finds_no_difference():
    assert mcnemar_exact(0, 0) == 1.0


def test_paired_permutation_separates_a_shift_from_noise():
    rng = np.random.default_rng(1)
    noise = rng.normal(size=60)
    assert paired_permutation(noise + 1.0) < 1e-3
    assert paired_permutation(noise) > 0.05


def test_paired_permutation_of_few_pairs_agrees_with_the_exact_enumeration():
    differences = np.array([0.3, 1.1, -0.2, 0.8, 0.5])
    signs = np.array(np.meshgrid(*[[-1, 1]] * 5)).reshape(5, -1).T
    means = np.abs((signs * differences).mean(axis=1))
    exact = np.mean(means >= abs(differences.mean()) - 1e-12)
    assert paired_permutation(differences, rounds=40_000) == pytest.approx(exact, abs=0.01)
    assert math.isclose(exact, 4 / 32)
