"""The snake report: Figs. 6-9, the training table and report.rrd from tiny runs."""

import csv
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ber_torchrl.evaluation.controllers import load_controller, load_weights
from ber_torchrl.learners.actor_critic import q_critics
from ber_torchrl.report.__main__ import main
from ber_torchrl.report.figures import mean_band
from ber_torchrl.report.snake import (
    candidate_actions,
    com_paths,
    median_run,
    q_map_rows,
    q_max_map,
    report_snake,
)
from ber_torchrl.runlog.recording import recorded_entities
from tests.fakes import drawn_figures
from tests.test_evaluate import NEAR, copy_run, train_run

FIGURES = ("fig6_fixed_target", "fig7_fixed_target_seed0", "fig9_fixed_target")


@pytest.fixture(scope="module")
def runs(tmp_path_factory, config_factory):
    root = tmp_path_factory.mktemp("sweep")
    return {
        algo: train_run(root / algo, config_factory, "task=fixed_target", NEAR, f"algo={algo}")
        for algo in ("ber", "ddpg", "ppo")
    }


@pytest.fixture(scope="module")
def report(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    with drawn_figures() as drawn:
        written = report_snake([runs["ber"].parent], out, grid=4, action_grid=2)
    return out, written, drawn


def test_figures_are_written(report):
    out, written, _ = report
    for name in FIGURES:
        assert (out / f"{name}.png").is_file() and out / f"{name}.png" in written


def test_each_figure_draws_what_its_caption_says(report):
    *_, drawn = report
    # Fig. 6: a curve per algorithm in each panel.
    curves = drawn["fig6_fixed_target.png"]["lines"]
    assert sorted(curves) == ["ber (1 seeds)", "ddpg (1 seeds)", "ppo (1 seeds)"]
    assert len({len(ys) for ys in curves.values()}) == 1
    # Fig. 7: a finite 4 × 4 Q-map per snapshot of each Q-critic run (not PPO).
    maps = drawn["fig7_fixed_target_seed0.png"]["images"]
    assert maps and len(maps) % 2 == 0
    assert all(m.shape == (4, 4) and np.isfinite(m).all() for m in maps)
    # Fig. 9: per algorithm, the path, x(t) and y(t) towards each of the three targets.
    paths = drawn["fig9_fixed_target.png"]["lines"]
    assert sorted(paths) == ["ber (seed 0)", "ddpg (seed 0)", "ppo (seed 0)"]
    assert all(len(ys) == 9 for ys in paths.values())


def test_the_band_of_a_success_rate_stays_within_0_and_1():
    # three seeds at 1, 1 and 0: mean ± SD would reach 1.24
    curves = np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    mean, low, high = mean_band(curves)
    assert (low >= 0).all() and (high <= 1).all() and (low <= mean).all() and (mean <= high).all()


def test_recording_holds_the_figures_as_images(report):
    out, *_ = report
    assert {f"/figures/{name}" for name in FIGURES} <= recorded_entities(out / "report.rrd")


def test_training_table_has_a_row_per_task_and_algo(report):
    out, *_ = report
    with (out / "snake_training.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted((row["task"], row["algo"]) for row in rows) == [
        ("fixed_target", a) for a in ("ber", "ddpg", "ppo")
    ]
    assert {"final_success_mean50", "final_distance_mean50", "eval_success"} <= set(rows[0])
    assert "| fixed_target | ber |" in (out / "snake_training.md").read_text()


def test_run_table_has_a_row_per_run_and_the_legend_names_the_sd(report):
    out, written, _ = report
    with (out / "snake_runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(row["algo"] for row in rows) == ["ber", "ddpg", "ppo"]
    assert {"to_90_in_50", "collapses", "window_episodes"} <= set(rows[0])
    assert "mean ± sample SD (ddof = 1)" in (out / "snake_training.md").read_text()
    assert out / "snake_comparisons.md" not in written  # one seed each: nothing over seeds


def test_q_map_takes_the_max_over_candidates_and_the_actor(runs):
    controller = load_controller(runs["ddpg"])
    xs, ys = np.array([-0.5, 0.5]), np.array([0.0])
    q_max = q_max_map(controller, xs, ys, action_grid=2)
    assert q_max.shape == (1, 2)
    network, params = q_critics(controller.learner.loss)[0]
    env = controller.env
    state = torch.zeros(1, 8)
    state[0, 0] = state[0, 6] = 0.5
    td = env.reset().update({env.state_key: state, env.goal_key: torch.tensor([[0.0, 0.5]])})
    td = td.expand(len(candidate_actions(2))).clone()
    with torch.no_grad(), params.to_module(network):
        td["action"] = candidate_actions(2)
        grid_best = network(td)["state_action_value"].max()
        actor = controller.learner.policy(td[:1].clone())
        actor_q = network(actor)["state_action_value"].squeeze()
    assert q_max[0, 1] == pytest.approx(max(grid_best, actor_q).item(), rel=1e-5)


def test_q_maps_follow_the_snapshots(runs):
    controller = load_controller(runs["ber"])
    xs = ys = np.linspace(-0.5, 0.5, 3)
    final = q_max_map(controller, xs, ys, action_grid=2)
    load_weights(controller, runs["ber"] / "snapshots" / "epoch00000.pt")
    assert not np.allclose(q_max_map(controller, xs, ys, action_grid=2), final)


def test_q_map_numbers_give_each_panels_peak():
    xs, ys = np.array([-1.0, 0.0, 1.0]), np.array([0.5, 1.5])
    values = np.array([[1.0, 2.0, 3.0], [0.0, 7.0, 0.0]])
    (row,) = q_map_rows({"ber": [("epoch 0", values)]}, xs, ys)
    assert row["max_q"] == 7.0 and row["max_q_at_target"] == 2.0
    assert row["max_q_distance_to_target_m"] == pytest.approx(1.0)


def test_q_map_numbers_are_written_beside_the_figure(report):
    out, *_ = report
    with (out / "fig7_fixed_target_seed0.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {row["algo"] for row in rows} == {"ber", "ddpg"}


def test_ppo_has_no_q_map(runs, report):
    assert q_critics(load_controller(runs["ppo"]).learner.loss) is None


def test_com_paths_start_at_the_origin_and_end_with_the_trial(runs):
    controller = load_controller(runs["ddpg"])
    paths = com_paths(controller, torch.tensor([[0.0, 0.01], [0.8, 0.1]]))
    assert [len(path) for path in paths] == [2, controller.config.task.max_steps + 1]
    assert np.allclose(paths[1][0], 0.0)


def test_median_controller_by_success_then_return():
    def run(name, success, ret):
        return SimpleNamespace(name=name, summary={"eval_success": success, "eval_return": ret})

    seeds = [run("a", 1.0, -5.0), run("b", 0.0, 9.0), run("c", 1.0, -9.0)]
    assert median_run(seeds).name == "c"


def test_report_command_refuses_a_dir_without_runs(tmp_path, capsys):
    assert main(["snake", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.startswith("error: no finished runs")


def test_q_map_panels_are_labelled_by_the_episodes_before_them(report):
    out, *_ = report
    with (out / "fig7_fixed_target_seed0.csv").open() as f:
        labels = [row["weights"] for row in csv.DictReader(f) if row["algo"] == "ber"]
    # TINY: snapshots before epochs 0 and 1, two epochs of task.num_envs = 1 episode each
    assert labels == ["episode 0", "episode 1", "episode 2 (final)"]


def test_report_command_refuses_a_damaged_summary_before_any_figure(runs, tmp_path, capsys):
    run = copy_run(runs["ber"], tmp_path / "damaged")
    (run / "summary.json").write_text('{"epochs": 2, "env_steps": []}')
    assert main(["snake", str(runs["ddpg"]), str(run), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {run}/summary.json: env_steps is a list, not an integer; "
        "the run's summary is damaged — rerun or remove it\n"
    )
    assert not (tmp_path / "out").exists()
