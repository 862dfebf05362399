"""Statistics over seeds against cases computed by hand and, where scipy has them, by scipy."""

import math

import numpy as np
import pytest

from ber_torchrl.evaluation.seed_statistics import (
    iqm,
    mann_whitney,
    optimality_gap,
    performance_profile,
    probability_of_improvement,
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


def test_probability_of_improvement_of_two_small_samples_by_hand():
    # of the 2 × 3 pairs, 3 wins X beats Y: (4, 1), (4, 3), (2, 1); 2 is below 3 and 5
    estimate, _ = probability_of_improvement([[4.0, 2.0]], [[1.0, 3.0, 5.0]])
    assert estimate == pytest.approx(3 / 6)
    estimate, _ = probability_of_improvement([[1.0, 3.0, 5.0]], [[4.0, 2.0]])
    assert estimate == pytest.approx(3 / 6)  # P(X > Y) + P(Y > X) = 1 without ties


def test_probability_of_improvement_counts_a_tie_as_half():
    # pairs of (2, 2) against (2, 1): two ties and two wins
    assert probability_of_improvement([[2.0, 2.0]], [[2.0, 1.0]])[0] == pytest.approx(3 / 4)
    # runs that never reached the level (-inf where fewer episodes win) tie with each other
    unreached = [[-np.inf, -100.0]], [[-np.inf, -200.0]]
    assert probability_of_improvement(*unreached)[0] == pytest.approx((0.5 + 0 + 1 + 1) / 4)


def test_probability_of_improvement_is_mann_whitneys_u_over_the_pairs():
    first, second = [3.1, 0.2, 5.5, 7.0, 1.1], [4.0, 6.6, 8.8, 9.1, 2.2, 10.0]
    u, _ = mann_whitney(first, second)
    assert probability_of_improvement([first], [second])[0] == pytest.approx(u / 30)


def test_probability_of_improvement_is_averaged_over_tasks():
    # task 1: X wins every pair (1); task 2: X loses every pair (0)
    first, second = [[5.0, 6.0], [0.0]], [[1.0], [3.0, 4.0]]
    assert probability_of_improvement(first, second)[0] == pytest.approx(0.5)


def test_performance_profile_at_a_threshold_counted_by_hand():
    # task 1: 2 of 4 runs above 0.5 (0.5 itself is not above); task 2: 1 of 2
    scores = [[0.2, 0.5, 0.7, 1.0], [0.9, 0.1]]
    (estimate, _), (at_zero, _) = performance_profile(scores, [0.5, 0.0])
    assert estimate == pytest.approx((2 / 4 + 1 / 2) / 2)
    assert at_zero == 1.0


def test_optimality_gap_by_hand():
    # max(1 - s, 0) of 0.2, 0.9, 1.3: 0.8, 0.1 and 0, a run above γ counting as at it
    assert optimality_gap([[0.2, 0.9, 1.3]])[0] == pytest.approx(0.9 / 3)
    assert optimality_gap([[0.2, 0.9, 1.3]], gamma=2.0)[0] == pytest.approx((1.8 + 1.1 + 0.7) / 3)


AGGREGATES = {
    "improvement": lambda x, y, **kw: probability_of_improvement([x], [y], **kw),
    "profile": lambda x, y, **kw: performance_profile([x], [0.5], **kw)[0],
    "gap": lambda x, y, **kw: optimality_gap([x], **kw),
}


@pytest.mark.parametrize("aggregate", AGGREGATES.values(), ids=AGGREGATES)
def test_the_interval_holds_the_estimate(aggregate):
    rng = np.random.default_rng(1)
    estimate, (low, high) = aggregate(rng.uniform(size=6), rng.uniform(size=5), n_boot=2000)
    assert low <= estimate <= high and low < high


@pytest.mark.slow  # 16 s on 2 loaded cores: out of the fast lane
@pytest.mark.parametrize("aggregate", AGGREGATES.values(), ids=AGGREGATES)
def test_the_interval_shrinks_with_more_runs(aggregate):
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0.2, 1.2, size=400), rng.uniform(size=400)
    few, many = (aggregate(x[:n], y[:n], n_boot=2000)[1] for n in (10, 400))
    assert many[1] - many[0] < (few[1] - few[0]) / 3


@pytest.mark.parametrize("aggregate", AGGREGATES.values(), ids=AGGREGATES)
def test_the_same_seed_gives_the_same_interval(aggregate):
    x, y = np.random.default_rng(3).uniform(size=(2, 7))
    assert aggregate(x, y, n_boot=500)[1] == aggregate(x, y, n_boot=500)[1]


def test_the_bootstrap_resamples_within_each_task():
    # every task's runs are equal: any mixing across tasks would give other values than 1/2
    first, second = [[1.0, 1.0], [0.0, 0.0]], [[0.5, 0.5], [0.5, 0.5]]
    assert probability_of_improvement(first, second, n_boot=500) == (0.5, (0.5, 0.5))


def test_the_aggregates_refuse_scores_not_given_per_task():
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement([[1.0], [2.0]], [[1.0]])
    with pytest.raises(ValueError, match="per task"):
        optimality_gap([0.5, 0.7])
