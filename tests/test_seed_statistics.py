"""Statistics over seeds against cases computed by hand and, where scipy has them, by scipy."""

import math

import numpy as np
import pytest

from ber_torchrl.evaluation.seed_statistics import (
    iqm,
    mann_whitney,
    sample_sd,
    stratified_bootstrap,
)


def test_iqm_of_eight_seeds_is_the_mean_of_the_middle_four():
    assert iqm(np.arange(1, 9)) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # order does not matter


def test_iqm_weighs_the_values_that_straddle_a_quartile_by_their_share():
    # n = 3: masses [0, 1/3], [1/3, 2/3], [2/3, 1] overlap [1/4, 3/4] by 1/12, 1/3, 1/12
    assert iqm([1.0, 2.0, 10.0]) == pytest.approx((1 + 4 * 2 + 10) / 6)
    # n = 5: 0.3 x2 + 0.4 x3 + 0.3 x4
    assert iqm([0.0, 1.0, 2.0, 4.0, 100.0]) == pytest.approx(0.3 * 1 + 0.4 * 2 + 0.3 * 4)
    assert iqm([5.0]) == 5.0 and iqm([1.0, 3.0]) == 2.0


def test_iqm_equals_the_quarter_trimmed_mean_when_n_is_divisible_by_four():
    stats = pytest.importorskip("scipy.stats")
    values = np.random.default_rng(0).normal(size=12)
    assert iqm(values) == pytest.approx(stats.trim_mean(values, 0.25))


def test_iqm_cuts_off_a_seed_that_never_reached_the_level_while_few_do():
    assert iqm([*range(1, 8), np.inf]) == pytest.approx(4.5)
    assert iqm([1.0, 2.0, np.inf]) == np.inf  # a third of the seeds is inside the middle half


def test_iqm_reduces_the_given_axis():
    rows = np.array([[1.0, 2.0, 3.0, 4.0], [4.0, 4.0, 4.0, 4.0]])
    assert np.allclose(iqm(rows), [2.5, 4.0]) and np.allclose(iqm(rows.T, axis=0), [2.5, 4.0])


def test_sample_sd_divides_by_n_minus_one():
    assert sample_sd([1.0, 2.0, 3.0]) == pytest.approx(1.0)  # the population SD is 0.816
    assert math.isnan(sample_sd([4.0]))


def test_the_bootstrap_of_identical_seeds_has_zero_width():
    low, high = stratified_bootstrap([[0.7, 0.7, 0.7]], np.mean)
    assert low == high == pytest.approx(0.7)
    low, high = stratified_bootstrap([[0.7] * 3], iqm)
    assert low == high == pytest.approx(0.7)
    same = stratified_bootstrap(
        [[3.0] * 3, [1.0] * 4], lambda a, b, axis: a.mean(axis) - b.mean(axis)
    )
    assert same == (2.0, 2.0)


def test_the_bootstrap_is_fixed_by_its_seed():
    values = np.random.default_rng(0).normal(size=6)
    interval = stratified_bootstrap([values], np.mean, n_boot=500)
    assert stratified_bootstrap([values], np.mean, n_boot=500) == interval
    assert stratified_bootstrap([values], np.mean, n_boot=500, seed=1) != interval


def test_the_bootstrap_of_two_seeds_has_the_hand_computed_interval():
    # resamples of (0, 1): means 0, 1/2, 1/2, 1 with chances 1/4, 1/2, 1/4; the 2.5 % and
    # 97.5 % quantiles are the extremes, the 30 % and 70 % ones the middle
    assert stratified_bootstrap([[0.0, 1.0]], np.mean) == (0.0, 1.0)
    assert stratified_bootstrap([[0.0, 1.0]], np.mean, confidence=0.4) == (0.5, 0.5)


def test_the_stratified_bootstrap_agrees_with_scipys_for_a_difference_of_means():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(3)
    first, second = rng.normal(1.0, 1.0, 12), rng.normal(0.0, 2.0, 9)

    def difference(a, b, axis):
        return a.mean(axis) - b.mean(axis)

    ours = stratified_bootstrap([first, second], difference, n_boot=40_000)
    theirs = stats.bootstrap(
        (first, second), difference, n_resamples=40_000, method="percentile", random_state=1
    ).confidence_interval
    width = theirs.high - theirs.low
    assert ours == pytest.approx((theirs.low, theirs.high), abs=0.03 * width)


def test_the_bootstrap_refuses_bad_input():
    with pytest.raises(ValueError, match="at least one seed"):
        stratified_bootstrap([[]], np.mean)
    with pytest.raises(ValueError, match="confidence"):
        stratified_bootstrap([[1.0]], np.mean, confidence=1.0)
    with pytest.raises(ValueError, match="reduce the last axis"):
        stratified_bootstrap([[1.0, 2.0]], lambda a, axis: a)


def test_mann_whitney_of_two_against_two_by_hand():
    # the 6 splits of ranks 1-4 give U = 0, 1, 2, 2, 3, 4; U = 0 and 4 are as far from 2
    assert mann_whitney([1.0, 2.0], [3.0, 4.0]) == (0.0, pytest.approx(2 / 6))


def test_mann_whitney_without_ties_equals_scipys_exact_test():
    stats = pytest.importorskip("scipy.stats")
    first, second = [3.1, 0.2, 5.5, 7.0, 1.1], [4.0, 6.6, 8.8, 9.1, 2.2, 10.0]
    expected = stats.mannwhitneyu(first, second, method="exact")
    assert mann_whitney(first, second) == (expected.statistic, pytest.approx(expected.pvalue))


def test_mann_whitney_with_ties_and_unreached_runs_equals_scipys_full_permutation():
    stats = pytest.importorskip("scipy.stats")
    first, second = [288, 200, 120, np.inf, 136], [168, 200, np.inf, 1024, 552, 688]
    finite = [[v if v < np.inf else 1e9 for v in group] for group in (first, second)]
    method = stats.PermutationMethod(n_resamples=np.inf)
    expected = stats.mannwhitneyu(*finite, method=method)
    assert mann_whitney(first, second) == (expected.statistic, pytest.approx(expected.pvalue))


def test_mann_whitney_refuses_an_empty_group():
    with pytest.raises(ValueError, match="both groups"):
        mann_whitney([], [1.0])
