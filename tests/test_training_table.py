"""The training tables' figures over seeds: the 50-episode window bounded from per-epoch
fractions, the collapses, and BER against a baseline over seeds, on runs made up here."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from ber_torchrl.episodes import first_episode_reaching
from ber_torchrl.evaluation.runs import Run
from ber_torchrl.evaluation.seed_statistics import iqm, mann_whitney
from ber_torchrl.report.runs import (
    Collapse,
    collapses,
    episodes_to_reach,
    lowest_after_success,
    reach_bounds,
)
from ber_torchrl.report.training_table import (
    comparison_rows,
    run_rows,
    training_rows,
    write_training_tables,
)


def _run(successes, num_envs=1, recorded=True, seed=0, algo="ber"):
    """A finished run of the given episode successes, B = ``num_envs`` an epoch; without
    ``recorded`` it keeps only each epoch's fraction, as runs before the column did."""
    successes = np.asarray(successes, dtype=float)
    per_epoch = successes.reshape(-1, num_envs).mean(1)
    epochs = len(per_epoch)
    metrics = {"epoch": np.arange(epochs), "success": per_epoch}
    metrics |= {key: np.zeros(epochs) for key in ("return", "distance", "deflection")}
    summary = {"wall_s": 1.0, "epochs_to_90": None, "eval_success": 1.0}
    config = {"seed": seed, "task": {"num_envs": num_envs, "name": "t"}, "algo": {"name": algo}}
    return Run(None, OmegaConf.create(config), metrics, summary, successes if recorded else None)


def _late_learner(zeros: int, length: int = 200) -> np.ndarray:
    return np.r_[np.zeros(zeros), np.ones(length - zeros)]


def test_a_run_that_recorded_its_episodes_is_bounded_by_its_exact_episode():
    successes = (np.random.default_rng(0).random(400) < np.linspace(0, 1, 400)).astype(float)
    exact = first_episode_reaching(successes, 0.9)
    assert reach_bounds(_run(successes, 8), 0.9) == (exact, exact)


def test_one_episode_an_epoch_is_exact_without_the_column():
    run = _run(_late_learner(37), recorded=False)
    assert reach_bounds(run, 0.9) == (82, 82) == (episodes_to_reach(run, 0.9),) * 2


def test_the_bounds_of_the_issues_case_by_hand():
    # BER's random-target seed 2: 8 epochs of 8 failures, 5 of 8 successes, then 7 of 8. The
    # window ending at episode 109 holds 5 episodes of epoch 14: 40 + (4 or 5) successes; the
    # one ending at 110 holds 6 of them: 40 + (5 or 6) >= 45 whatever their order.
    epoch_14 = [1, 1, 1, 1, 1, 1, 1, 0]
    successes = np.r_[np.zeros(64), np.ones(40), epoch_14, np.zeros(8)]
    assert reach_bounds(_run(successes, 8, recorded=False), 0.9) == (109, 110)
    assert reach_bounds(_run(successes, 8, recorded=False), 0.99) == (None, None)


def test_every_order_inside_the_epochs_reaches_the_level_within_the_bounds():
    rng = np.random.default_rng(1)
    successes = (rng.random(480) < np.linspace(0.2, 1.0, 480)).astype(float)
    earliest, latest = reach_bounds(_run(successes, 8, recorded=False), 0.9)
    epochs = successes.reshape(-1, 8)
    found = set()
    for _ in range(300):
        shuffled = np.array([rng.permutation(epoch) for epoch in epochs]).ravel()
        found.add(first_episode_reaching(shuffled, 0.9))
    assert earliest <= min(found) and max(found) <= latest
    # the earliest is reached by the order that puts a cut epoch's successes in the window
    assert earliest < latest


def test_a_collapse_is_a_fall_below_a_fifth_after_reaching_a_half():
    # the window of 50 holds all ones at episode 160, falls under 10 ones at 201, is back to
    # 25 at 285
    successes = np.r_[np.zeros(60), np.ones(100), np.zeros(100), np.ones(100)]
    assert collapses(_run(successes)) == [Collapse(1.0, 201, 0.0, 285)]


def test_neither_a_slow_start_nor_a_shallow_dip_is_a_collapse():
    dip = np.r_[np.ones(100), np.tile([1, 1, 1, 0, 0], 40), np.ones(50)]  # down to 0.6
    assert collapses(_run(np.r_[np.zeros(100), np.ones(100)])) == []
    assert collapses(_run(dip)) == []


def test_the_lowest_after_success_is_the_deepest_dip_after_first_reaching_a_half():
    dip = np.r_[np.ones(100), np.tile([1, 1, 1, 0, 0], 40), np.ones(50)]  # down to 0.6
    assert lowest_after_success(_run(dip)) == pytest.approx(0.6)
    assert lowest_after_success(_run(np.zeros(100))) is None


def test_a_collapse_without_recovery_is_reported_open():
    (collapse,) = collapses(_run(np.r_[np.ones(100), np.zeros(100)]))
    assert collapse.recovered is None and "not back" in str(collapse)


def _groups():
    ber = [_run(_late_learner(z), seed=s) for s, z in enumerate((10, 30, 150))]
    ddpg = [_run(_late_learner(z), seed=s, algo="ddpg") for s, z in enumerate((40, 60, 80))]
    return {("t", "ber"): ber, ("t", "ddpg"): ddpg}


def test_the_training_table_gives_the_sample_sd_and_the_iqm_over_seeds():
    rows = {row["algo"]: row for row in training_rows(_groups())}
    reached = [55, 75, 195]  # each run's zeros + 45
    sd = np.std(reached, ddof=1)
    assert rows["ber"]["episodes_to_90"] == f"{np.mean(reached):.0f} ± {sd:.0f} (3/3)"
    assert rows["ber"]["to_90_in_50_iqm"] == f"{iqm(reached):.0f}"
    assert rows["ber"]["collapses"] == "0 (0/3 runs)"


def test_the_comparison_tests_the_seeds_of_both_algorithms():
    (row,) = comparison_rows(_groups())
    u, p = mann_whitney([55, 75, 195], [85, 105, 125])
    assert row["comparison"] == "ber vs ddpg" and row["Mann-Whitney U"] == f"{u:g}"
    assert row["p (exact, two-sided)"] == f"{p:.3f}"
    assert (
        row["median"] == "75 vs 105" and row["IQM difference"] == f"{iqm([55, 75, 195]) - 105:.0f}"
    )


def test_the_comparison_gives_the_chance_that_a_ber_run_gets_there_first():
    (row,) = comparison_rows(_groups())
    # episodes to 90 %: BER 55, 75, 195 against DDPG 85, 105, 125; 55 and 75 are first
    # against all three, 195 against none: 6 of the 9 pairs
    assert row["P(first)"] == f"{6 / 9:.2f}"


def test_runs_that_never_get_there_tie_in_the_chance_of_getting_there_first():
    never = [_run(np.zeros(200), seed=s, algo=a) for s, a in ((0, "ber"), (1, "ddpg"))]
    groups = {("t", "ber"): never[:1], ("t", "ddpg"): never[1:]}
    groups = {key: runs * 2 for key, runs in groups.items()}  # two seeds each, all unreached
    (row,) = comparison_rows(groups)
    assert (row["P(first)"], row["P's 95 % interval"]) == ("0.50", "[0.50, 0.50]")


def test_the_comparison_at_50_percent_reads_the_episodes_to_50():
    (row,) = comparison_rows(_groups(), level=0.5)
    # a late learner with z zeros first has 25 successes in its last 50 at episode z + 25
    assert row["episodes to"] == "50 %" and row["median"] == "55 vs 85"


def test_each_ber_is_compared_once_with_each_other_algorithm_at_50_and_90_percent(tmp_path):
    groups = _groups()
    groups[("t", "ber_distil")] = [
        _run(_late_learner(z), seed=s, algo="ber_distil") for s, z in enumerate((20, 30, 40))
    ]
    write_training_tables(groups, tmp_path)
    lines = (tmp_path / "snake_comparisons.md").read_text().splitlines()
    pairs = [line.split(" | ")[1:3] for line in lines if line.startswith("| t |")]
    assert pairs == [
        [level, pair]
        for level in ("50 %", "90 %")
        for pair in ("ber vs ddpg", "ber vs ber_distil", "ber_distil vs ddpg")
    ]


def test_a_bounded_run_gives_its_range_and_an_exact_one_its_episode():
    bounded = _run(np.r_[np.zeros(64), np.ones(40), [1, 1, 1, 1, 1, 1, 1, 0], np.ones(8)], 8, False)
    rows = run_rows({("t", "ber"): [bounded, _run(_late_learner(37), seed=1)]})
    assert [row["to_90_in_50"] for row in rows] == ["109 to 110", "82"]
    assert rows[0]["window_episodes"] == 56 and rows[1]["window_episodes"] == 50
