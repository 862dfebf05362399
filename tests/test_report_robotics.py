"""The robotics study's report: our runs and SB3's read as the same per-episode record, and
the steps to 90 % read against env steps."""

import csv
import json

import numpy as np
import pytest

from ber_torchrl.evaluation.runs import RunError
from ber_torchrl.report.__main__ import main
from ber_torchrl.report.robotics import (
    Learning,
    _plot,
    on_grid,
    reached,
    report_robotics,
    table_rows,
    write_aggregates,
)
from tests.cli import train_cli
from tests.fakes import drawn_figures


def _learning(successes, steps, learner="her", seed=0, test=1.0, task="fetch_reach") -> Learning:
    return Learning(task, learner, seed, np.array(successes, float), np.array(steps), 1.0, test)


def test_steps_to_90_are_the_steps_by_the_end_of_the_first_episode_whose_last_50_reach_it():
    successes = [0] * 10 + [1] * 45 + [0] * 5
    steps = np.arange(1, 61) * 10
    # episode 55 is the first whose last 50 hold 45 successes
    assert reached(_learning(successes, steps)) == (55, 550)


def test_a_run_that_never_reaches_90_ranks_last():
    rows = table_rows(
        {
            ("fetch_reach", "her"): [_learning([1] * 60, np.arange(1, 61), seed=s) for s in (0, 1)]
            + [_learning([0] * 60, np.arange(1, 61), seed=2)]
        }
    )
    assert rows[0]["reached_90"] == "2/3"
    assert rows[0]["env_steps_to_90_95ci"].endswith("never]")


def test_the_success_on_the_step_grid_is_that_of_the_last_episode_ended_by_then():
    learning = _learning([1, 0, 1, 1], [10, 20, 30, 40])
    # moving means over the episodes so far: 1, 1/2, 2/3, 3/4
    assert on_grid(learning, np.array([5, 10, 25, 35, 40])) == pytest.approx(
        [0, 1, 0.5, 2 / 3, 0.75]
    )


def test_the_curves_run_to_the_end_of_the_longest_run(tmp_path):
    groups = {
        ("fetch_reach", "her"): [_learning([1] * 60, np.arange(1, 61) * 10)],
        ("fetch_reach", "ber"): [_learning([0] * 60, np.arange(1, 61) * 100, learner="ber")],
    }
    with drawn_figures() as drawn:
        _plot(groups, tmp_path)
    (xlim,) = drawn["robotics_fetch_reach.png"]["xlims"]
    assert xlim[1] >= 6000


def _sb3_run(path, seed, successes):
    path.mkdir(parents=True)
    with (path / "episodes.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode", "env_steps", "success", "success_mean50", "wall_s"])
        for i, success in enumerate(successes, 1):
            writer.writerow([i, 50 * i, success, 0, i])
    summary = {"task": "fetch_reach", "seed": seed, "wall_s": 9.0, "eval_success": 0.5}
    (path / "summary.json").write_text(json.dumps(summary))


def test_sb3_runs_read_back_from_their_own_files(tmp_path):
    for seed in (0, 1):
        _sb3_run(tmp_path / "runs" / "fetch_reach" / "sb3_her" / f"seed{seed}", seed, [1] * 60)
    report_robotics([tmp_path / "runs"], tmp_path / "out")
    with (tmp_path / "out" / "robotics_table.csv").open() as f:
        (row,) = csv.DictReader(f)
    assert (row["learner"], row["seeds"], row["reached_90"]) == ("sb3_her", "2", "2/2")
    assert row["env_steps_to_90_iqm"] == "2500"
    assert (tmp_path / "out" / "robotics_fetch_reach.png").is_file()


def test_the_command_line_writes_the_report(tmp_path, capsys):
    _sb3_run(tmp_path / "runs" / "fetch_reach" / "sb3_her" / "seed0", 0, [1] * 60)
    assert main(["robotics", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0
    assert "robotics_table.md" in capsys.readouterr().out


def test_a_directory_without_runs_is_refused(tmp_path):
    with pytest.raises(RunError, match="no finished goal-task runs"):
        report_robotics([tmp_path], tmp_path / "out")


def test_our_episodes_share_their_epochs_step_count_backward_trials_included(tmp_path):
    pytest.importorskip(
        "gymnasium_robotics", reason="needs the robotics extra: pip install -e '.[robotics]'"
    )
    run = tmp_path / "runs" / "ber"
    overrides = ["algo=ber", "task=fetch_reach", "epochs=2", "algo.updates_per_epoch=2"]
    result = train_cli(run, *overrides, "eval_episodes=1", "threads=1", "rerun.enabled=false")
    assert result.returncode == 0, result.stderr[-2000:]
    report_robotics([tmp_path / "runs"], tmp_path / "out")
    with (tmp_path / "out" / "robotics_runs.csv").open() as f:
        (row,) = csv.DictReader(f)
    with (run / "metrics.csv").open() as f:
        last = list(csv.DictReader(f))[-1]
    assert (row["learner"], row["episodes"]) == ("ber", "8")
    assert row["env_steps"] == last["env_steps"]


def _runs(learner, tests, task="fetch_reach", successes=(1,) * 60):
    return [
        _learning(successes, np.arange(1, 61), learner, s, t, task) for s, t in enumerate(tests)
    ]


def test_each_arm_is_compared_with_its_base_by_the_probability_of_improvement(tmp_path):
    groups = {
        ("fetch_reach", "her"): _runs("her", [0.9, 0.5]),
        ("fetch_reach", "sb3_her"): _runs("sb3_her", [0.7, 0.5, 0.3]),
    }
    write_aggregates(groups, tmp_path)
    with (tmp_path / "robotics_improvement.csv").open() as f:
        test, steps = csv.DictReader(f)
    # her over sb3_her on test success: 0.9 beats all three, 0.5 ties one and beats one
    assert (test["comparison"], test["P(X > Y)"]) == ("her over sb3_her", f"{4.5 / 6:.2f}")
    assert steps["P(X > Y)"] == "0.50"  # every run reaches 90 % at the same step
    assert (tmp_path / "robotics_profiles.png").is_file()


def test_the_probability_of_improvement_over_all_tasks_averages_them(tmp_path):
    groups = {
        (task, learner): _runs(learner, tests, task)
        for task, wins in (("fetch_reach", True), ("point_maze_open", False))
        for learner, tests in (("her", [1.0 if wins else 0.0]), ("sb3_her", [0.5]))
    }
    write_aggregates(groups, tmp_path)
    with (tmp_path / "robotics_improvement.csv").open() as f:
        rows = [row for row in csv.DictReader(f) if row["measure"] == "test success"]
    assert [(r["task"], r["P(X > Y)"]) for r in rows] == [
        ("fetch_reach", "1.00"),
        ("point_maze_open", "0.00"),
        ("all tasks", "0.50"),
    ]


def test_the_profiles_draw_each_learner_on_each_task_it_ran(tmp_path):
    groups = {
        ("fetch_reach", "her"): _runs("her", [0.9, 0.5]),
        ("fetch_reach", "ddpg"): _runs("ddpg", [0.2]),
    }
    with drawn_figures() as drawn:
        write_aggregates(groups, tmp_path)
    lines = drawn["robotics_profiles.png"]["lines"]
    assert sorted(lines) == ["ddpg", "her"]
    # her's runs at 0.9 and 0.5: both above τ = 0, one above τ = 0.5, none above 0.9
    assert lines["her"][0][[0, 50, 90]] == pytest.approx([1.0, 0.5, 0.0])


def test_no_comparison_table_without_an_arm_and_its_base(tmp_path):
    write_aggregates({("fetch_reach", "her"): _runs("her", [0.9])}, tmp_path)
    assert not (tmp_path / "robotics_improvement.md").exists()
