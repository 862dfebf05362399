"""The paper's test protocol (Table I) on tiny trained snake runs."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.build import env_from_config, learner_from_config
from ber_torchrl.envs.snake import RING_RADII
from ber_torchrl.evaluate import main
from ber_torchrl.evaluation.controllers import load_controller, load_weights
from ber_torchrl.evaluation.protocol import (
    controller_trial,
    draw_test_targets,
    evaluate_controller,
)
from ber_torchrl.evaluation.runs import SUMMARY_FIELDS, RunError, load_config, read_summary
from ber_torchrl.evaluation.snake_planner import GreedyPlanner
from ber_torchrl.evaluation.study import evaluate_runs
from ber_torchrl.evaluation.table_one import METRICS
from ber_torchrl.training import train
from ber_torchrl.trials import run_trial, trial_stats

#: A fixed target the robot reaches within TINY's 4 periods (the default 0.5 m is refused).
NEAR = "task.target=[0,0.1]"
TINY = (
    "epochs=2",
    "task.max_steps=4",
    "eval_episodes=1",
    "rerun.enabled=false",
    "snapshot_epochs=[0,1]",
    "algo.warmup_epochs=0",  # updates in both epochs, so the snapshots differ
    "algo.updates_per_epoch=2",
    "algo.batch_size=8",
    "algo.hidden_sizes=[16]",
)
TARGETS = 4
ROOT = Path(__file__).resolve().parents[1]


def train_run(directory, config_factory, *overrides):
    """A finished tiny run in ``directory``."""
    config = config_factory(*TINY, *overrides)
    train(config, directory, directory.name)
    return directory


@pytest.fixture(scope="module")
def runs(tmp_path_factory, config_factory):
    root = tmp_path_factory.mktemp("sweep")
    return {
        (algo, seed): train_run(
            root / f"{algo}{seed}",
            config_factory,
            "task=fixed_target",
            NEAR,
            f"algo={algo}",
            f"seed={seed}",
        )
        for algo, seed in (("ber", 0), ("ddpg", 0), ("ddpg", 1), ("ppo", 0))
    }


@pytest.fixture(scope="module")
def evaluation(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluation")
    evaluate_runs([next(iter(runs.values())).parent], out, targets=TARGETS, seed=3)
    return out


def _rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_saved_config_rebuilds_the_typed_config(runs, config_factory):
    config = load_config(runs["ber", 0])
    assert config == config_factory(*TINY, "task=fixed_target", NEAR, "algo=ber", "seed=0")


def test_test_targets_are_drawn_once_from_the_whole_half_ring():
    targets = draw_test_targets(200, seed=5)
    radius = torch.linalg.vector_norm(targets, dim=-1)
    assert torch.equal(targets, draw_test_targets(200, seed=5))
    assert ((radius >= RING_RADII[0] - 1e-6) & (radius <= RING_RADII[1] + 1e-6)).all()
    assert (targets[:, 1] >= 0).all() and (targets[:, 0] < -0.5).any()  # both quarters
    assert not torch.equal(targets, draw_test_targets(200, seed=6))


def test_every_controller_sees_the_same_targets(runs, evaluation):
    rows = _rows(evaluation / "per_target.csv")
    by_run = {}
    for row in rows:
        by_run.setdefault(row["run"], []).append((row["x"], row["y"]))
    assert len(by_run) == len(runs) + 1  # and the planner
    assert len({tuple(targets) for targets in by_run.values()}) == 1
    expected = draw_test_targets(TARGETS, seed=3)
    assert np.allclose(np.array(next(iter(by_run.values())), dtype=float), expected, atol=1e-4)


def test_the_trial_runs_to_the_given_targets(runs):
    targets = draw_test_targets(TARGETS, seed=3)
    controller = load_controller(runs["ddpg", 0])
    env, trajectory = controller_trial(controller, targets)
    assert torch.equal(trajectory[env.goal_key][:, 0], targets)


def test_table_has_one_column_per_algorithm_and_the_four_metrics(evaluation):
    rows = _rows(evaluation / "table1_fixed_target.csv")
    assert [row["metric"] for row in rows] == [label for label, _, _ in METRICS] + ["seeds"]
    assert list(rows[0]) == ["metric"] + [
        f"{a}_{s}" for a in ("ppo", "ddpg", "ber", "planner") for s in ("mean", "sd")
    ]
    assert rows[-1]["ddpg_mean"] == "2" and rows[-1]["ber_mean"] == "1"
    markdown = (evaluation / "table1_fixed_target.md").read_text()
    assert "| metric | ppo | ddpg | ber | planner |" in markdown and "success rate (%)" in markdown


def test_planner_column_equals_a_direct_planner_trial(runs, evaluation):
    config = load_config(runs["ber", 0])
    env = env_from_config(config.task, TARGETS, seed=0, evaluation=True)
    start = TensorDict({env.goal_key: draw_test_targets(TARGETS, seed=3)}, batch_size=[TARGETS])
    with torch.no_grad():
        stats = trial_stats(run_trial(env, GreedyPlanner(env), start), env)
    row = next(row for row in _rows(evaluation / "per_run.csv") if row["algo"] == "planner")
    assert row["seed"] == "" and row["epochs"] == ""
    for key in ("success", "distance", "velocity", "return"):
        assert float(row[key]) == pytest.approx(stats[key].float().mean().item(), rel=1e-4)


def test_runs_on_different_robots_are_refused(runs, tmp_path, config_factory):
    other = train_run(
        tmp_path / "per_section",
        config_factory,
        "task=fixed_target",
        NEAR,
        "algo=ddpg",
        "task.robot.wiring=per_section",
    )
    with pytest.raises(RunError, match="differ in their task settings"):
        evaluate_runs([runs["ddpg", 0], other], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_success_by_angle_pools_the_seeds_per_bin(evaluation):
    rows = _rows(evaluation / "success_by_angle_fixed_target.csv")
    targets = draw_test_targets(TARGETS, seed=3)
    alpha = torch.rad2deg(torch.atan2(targets[:, 1], targets[:, 0]))
    assert [int(row["targets"]) for row in rows] == [
        int(((alpha >= low) & (alpha < low + 30)).sum()) for low in range(0, 180, 30)
    ]
    per_target = [row for row in _rows(evaluation / "per_target.csv") if row["algo"] == "ddpg"]
    for row in rows:
        low, high = map(float, row["alpha (deg)"].split("-"))
        inside = [
            float(t["success"])
            for t in per_target
            if low <= math.degrees(math.atan2(float(t["y"]), float(t["x"]))) < high
        ]
        if inside:
            assert float(row["ddpg"]) == pytest.approx(100 * np.mean(inside), abs=0.5)


def test_runs_trained_with_other_batch_sizes_share_one_table(runs, tmp_path, config_factory):
    other = train_run(
        tmp_path / "wide",
        config_factory,
        "task=fixed_target",
        NEAR,
        "algo=ddpg",
        "task.num_envs=2",
        "seed=5",
    )
    evaluate_runs([runs["ddpg", 0], other], tmp_path / "out", targets=2, planner=False)
    seeds = [row["seed"] for row in _rows(tmp_path / "out" / "per_run.csv")]
    assert sorted(seeds) == ["0", "5"]


def test_no_planner_leaves_the_column_out(runs, tmp_path):
    assert (
        main([str(runs["ppo", 0]), "--out", str(tmp_path), "--targets", "2", "--no-planner"]) == 0
    )
    assert {row["algo"] for row in _rows(tmp_path / "per_run.csv")} == {"ppo"}


def test_table_averages_the_seeds(evaluation):
    per_run = [row for row in _rows(evaluation / "per_run.csv") if row["algo"] == "ddpg"]
    distance = [float(row["distance"]) for row in per_run]
    table = {row["metric"]: row for row in _rows(evaluation / "table1_fixed_target.csv")}
    row = table["average distance (m/m)"]
    assert float(row["ddpg_mean"]) == pytest.approx(np.mean(distance), rel=1e-4)
    assert float(row["ddpg_sd"]) == pytest.approx(np.std(distance, ddof=1), rel=1e-3, abs=1e-6)
    assert row["planner_sd"] == ""  # one "seed": no spread to give


def test_figures_equal_a_direct_greedy_trial(runs, evaluation):
    """Built here from the run's parts, not through the evaluation's loading."""
    run = runs["ber", 0]
    config = load_config(run)
    env = env_from_config(config.task, TARGETS, seed=0, evaluation=True)
    learner = learner_from_config(env, config.algo, config.epochs)
    learner.loss.load_state_dict(torch.load(run / "checkpoint.pt", weights_only=False)["loss"])
    start = TensorDict({env.goal_key: draw_test_targets(TARGETS, seed=3)}, batch_size=[TARGETS])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        stats = trial_stats(run_trial(env, learner.policy, start), env)
    row = next(row for row in _rows(evaluation / "per_run.csv") if row["run"] == str(run))
    for key in ("success", "distance", "deflection", "velocity", "return"):
        assert float(row[key]) == pytest.approx(stats[key].float().mean().item(), rel=1e-4)
    table = {row["metric"]: row for row in _rows(evaluation / "table1_fixed_target.csv")}
    success = float(table["success rate (%)"]["ber_mean"])
    assert success == pytest.approx(100 * stats["success"].mean().item())


def test_success_counts_a_reached_target(runs):
    """A target within ε of the start is reached at the first step; a far one is not."""
    targets = torch.tensor([[0.0, 0.01], [0.9, 0.1]])
    stats = evaluate_controller(load_controller(runs["ddpg", 0]), targets).figures
    assert stats["success"].tolist() == [1.0, 0.0] and stats["length"][0] == 1


def test_main_writes_the_tables(runs, tmp_path, capsys):
    assert main([str(runs["ppo", 0]), "--out", str(tmp_path), "--targets", "2"]) == 0
    assert (tmp_path / "table1_fixed_target.md").is_file()
    assert str(tmp_path / "per_run.csv") in capsys.readouterr().out


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: None, "no finished runs"),
        (lambda d: (d / "config.yaml").write_text("task: {name: fixed_target}\n"), "not finished"),
        (lambda d: d.rmdir(), "no such directory"),
    ],
)
def test_a_dir_that_is_not_a_finished_run_is_refused(tmp_path, capsys, make, message):
    directory = tmp_path / "not_a_run"
    directory.mkdir()
    make(directory)
    assert main([str(directory), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_run_of_another_task_is_refused(runs, tmp_path):
    directory = tmp_path / "bitflip"
    directory.mkdir()
    for name in ("summary.json", "checkpoint.pt"):
        (directory / name).write_bytes((runs["ber", 0] / name).read_bytes())
    config = (runs["ber", 0] / "config.yaml").read_text()
    assert "name: fixed_target" in config
    (directory / "config.yaml").write_text(config.replace("name: fixed_target", "name: bitflip"))
    with pytest.raises(RunError, match="not a snake task"):
        evaluate_runs([directory], tmp_path / "out")


@pytest.mark.parametrize(
    ("module", "args"),
    [
        ("ber_torchrl.evaluate", []),
        ("ber_torchrl.report", []),
        ("ber_torchrl.report", ["snake"]),
        ("ber_torchrl.archive", []),
    ],
)
def test_help_answers_before_torch_loads(module, args):
    probe = (
        "import runpy, sys\n"
        f"sys.argv = ['{module}', *{args!r}, '--help']\n"
        "try:\n"
        f"    runpy.run_module('{module}', run_name='__main__')\n"
        "except SystemExit:\n"
        "    print('torch' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.stdout.splitlines()[-1] == "False" and "usage:" in result.stdout


def test_a_sweep_folder_with_an_unfinished_run_leaves_it_out_with_a_note(runs, tmp_path, capsys):
    sweep = tmp_path / "sweep"
    for name in ("finished", "unfinished"):
        (sweep / name).mkdir(parents=True)
        for path in runs["ber", 0].iterdir():
            if path.is_file():
                (sweep / name / path.name).write_bytes(path.read_bytes())
    (sweep / "unfinished" / "summary.json").unlink()
    assert main([str(sweep), "--out", str(tmp_path / "out"), "--targets", "2"]) == 0
    assert f"note: {sweep / 'unfinished'}: not finished, left out" in capsys.readouterr().err


def test_statistics_pool_seeds_and_pair_ber_with_each_baseline_on_shared_seeds(evaluation):
    text = (evaluation / "statistics_fixed_target.md").read_text()
    rows = [r for r in _rows(evaluation / "per_target.csv") if r["task"] == "fixed_target"]
    ddpg = [r for r in rows if r["algo"] == "ddpg"]
    successes = sum(float(r["success"]) == 1 for r in ddpg)
    assert f"| ddpg | {2 * TARGETS} | {successes} |" in text  # both seeds pooled
    assert f"| ber vs ddpg | {TARGETS} |" in text  # only seed 0 is shared
    assert f"| ber vs ppo | {TARGETS} |" in text and "ber vs planner" not in text


def test_the_statistics_speak_of_seeds_and_say_what_the_paired_tests_test(evaluation):
    text = (evaluation / "statistics_fixed_target.md").read_text()
    assert "| ddpg | 2 |" in text and "stratified bootstrap over seeds" in text
    # BER has one seed here: too few for an interval of its difference over seeds
    assert "BER against each baseline over seeds" not in text
    assert "not the algorithms" in text.split("McNemar")[1]  # said beside the p-values


def test_the_tables_rebuilt_from_per_target_csv_are_those_of_the_evaluation(evaluation, tmp_path):
    from ber_torchrl.report.__main__ import main as report

    assert report(["table1", str(evaluation), "--out", str(tmp_path)]) == 0
    for name in ("table1_fixed_target.csv", "success_by_angle_fixed_target.csv"):
        rebuilt, evaluated = _rows(tmp_path / name), _rows(evaluation / name)
        assert [list(row) for row in rebuilt] == [list(row) for row in evaluated]
        for ours, theirs in zip(rebuilt, evaluated, strict=True):  # per_target.csv: 6 digits
            for key, cell in theirs.items():
                same = cell == ours[key] or float(cell) == pytest.approx(float(ours[key]), 1e-4)
                assert same, (name, key)
    wilson = [
        (p / "statistics_fixed_target.md").read_text().split("Wilson")[2].split("\n\n")[1]
        for p in (evaluation, tmp_path)
    ]
    assert wilson[0] == wilson[1]


def test_a_rebuild_without_a_per_target_csv_is_a_one_line_error(tmp_path, capsys):
    from ber_torchrl.report.__main__ import main as report

    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    assert report(["table1", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert report(["table1", str(tmp_path / "other.csv"), "--out", str(tmp_path / "out")]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert errors[0] == f"error: {tmp_path / 'per_target.csv'}: no such file"
    assert errors[1].endswith("not a per_target.csv of python -m ber_torchrl.evaluate")
    assert not (tmp_path / "out").exists()


def test_a_snapshot_is_tested_in_place_of_the_final_networks(runs, tmp_path):
    run = runs["ddpg", 0]
    evaluate_runs([run], tmp_path / "snap", targets=TARGETS, seed=3, planner=False, snapshot=0)
    (row,) = _rows(tmp_path / "snap" / "per_run.csv")
    controller = load_controller(run)
    load_weights(controller, run / "snapshots" / "epoch00000.pt")
    expected = evaluate_controller(controller, draw_test_targets(TARGETS, 3)).figures
    assert float(row["return"]) == pytest.approx(float(expected["return"].mean()), rel=1e-5)


def test_a_missing_snapshot_is_refused_before_any_work(runs, tmp_path):
    with pytest.raises(RunError, match="epoch00007.pt"):
        evaluate_runs([runs["ddpg", 0]], tmp_path / "out", snapshot=7)
    assert not (tmp_path / "out").exists()


def copy_run(run, to):
    """The files of ``run`` (not its snapshots) in a new directory ``to``."""
    to.mkdir(parents=True)
    for path in run.iterdir():
        if path.is_file():
            (to / path.name).write_bytes(path.read_bytes())
    return to


def _edited(summary_path, **fields):
    """The text of summary.json with ``fields`` set (removed where their value is DROP)."""
    summary = json.loads(summary_path.read_text())
    for key, value in fields.items():
        if value is DROP:
            del summary[key]
        else:
            summary[key] = value
    return json.dumps(summary)


DROP = object()
#: Damaged summaries, each as (what summary.json holds, given the good one's path; the message).
DAMAGED_SUMMARIES = {
    "not JSON": (lambda path: "{not json", "summary.json: not valid JSON ("),
    "empty": (lambda path: "", "summary.json: not valid JSON ("),
    "a list": (lambda path: "[1, 2]", "summary.json: holds a list, not an object of fields"),
    "no fields": (lambda path: "{}", "summary.json: epochs is missing"),
    "no epochs_to_90": (
        lambda path: _edited(path, epochs_to_90=DROP),
        "summary.json: epochs_to_90 is missing",
    ),
    "no eval_success": (  # the run's config.yaml asks for test episodes
        lambda path: _edited(path, eval_success=DROP),
        "summary.json: eval_success is missing",
    ),
    "a string for a number": (
        lambda path: _edited(path, wall_s="12"),
        'summary.json: wall_s is "12" (a string), not a number',
    ),
    "a float for an integer": (
        lambda path: _edited(path, env_steps=8.5),
        "summary.json: env_steps is 8.5, not an integer",
    ),
    "a boolean for an integer": (
        lambda path: _edited(path, episodes_to_90=True),
        "summary.json: episodes_to_90 is true, not an integer or null",
    ),
    "null for a number": (
        lambda path: _edited(path, final_success_mean50=None),
        "summary.json: final_success_mean50 is null, not a number",
    ),
    "an env's figure not a number": (
        lambda path: _edited(path, eval_distance=[0.5]),
        "summary.json: eval_distance is a list, not a number",
    ),
    "epochs not the config's": (
        lambda path: _edited(path, epochs=3),
        "summary.json: epochs is 3 but config.yaml says 2",
    ),
}


@pytest.mark.parametrize("kind", DAMAGED_SUMMARIES)
def test_a_damaged_summary_is_refused_in_one_line_before_any_table(runs, tmp_path, capsys, kind):
    damage, message = DAMAGED_SUMMARIES[kind]
    run = copy_run(runs["ber", 0], tmp_path / "sweep" / "damaged")
    copy_run(runs["ddpg", 0], tmp_path / "sweep" / "good")
    (run / "summary.json").write_text(damage(run / "summary.json"))
    for named in (run, run.parent):  # the run itself, or the folder that holds it
        out = tmp_path / f"out_{named.name}"
        assert main([str(named), "--out", str(out), "--targets", "2"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {run}/{message}") and err.count("\n") == 1
        assert err.rstrip().endswith("the run's summary is damaged — rerun or remove it")
        assert not out.exists()


def test_metrics_of_other_epochs_than_the_summary_are_refused(runs, tmp_path, capsys):
    run = copy_run(runs["ber", 0], tmp_path / "run")
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text("".join(lines[:-1]))  # epoch 1 lost
    assert main([str(run), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {run}/metrics.csv: 1 rows but summary.json says 2 epochs; " + (
        "the run's outputs disagree — rerun or remove it\n"
    )
    assert not (tmp_path / "out").exists()


def test_a_summary_as_train_writes_it_is_read_back(runs, tmp_path):
    summary = json.loads((runs["ber", 0] / "summary.json").read_text())
    assert read_summary(runs["ber", 0]) == summary
    assert set(SUMMARY_FIELDS) <= set(summary)  # the fields checked are the fields written
    # A run that never reached 90 % has nulls; a float may be written as an integer.
    run = copy_run(runs["ber", 0], tmp_path / "run")
    never = {"epochs_to_90": None, "episodes_to_90": None, "env_steps_to_90": None}
    (run / "summary.json").write_text(_edited(run / "summary.json", wall_s=3, **never))
    assert read_summary(run)["epochs_to_90"] is None


def test_a_run_without_test_episodes_needs_no_eval_fields(runs, tmp_path):
    run = copy_run(runs["ber", 0], tmp_path / "untested")
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(
        json.dumps({key: value for key, value in summary.items() if "eval_" not in key})
    )
    with pytest.raises(RunError, match="eval_return is missing"):
        read_summary(run)
    config = (run / "config.yaml").read_text()
    assert "eval_episodes: 1\n" in config
    (run / "config.yaml").write_text(config.replace("eval_episodes: 1\n", "eval_episodes: 0\n"))
    assert "eval_success" not in read_summary(run)


#: What each tool's --help must name: (command after python -m, files it writes).
HELP = {
    "evaluate": (["ber_torchrl.evaluate"], ["table1_<task>.md", "per_run.csv"]),
    "archive": (["ber_torchrl.archive"], ["policy.pt"]),
    "report": (["ber_torchrl.report"], ["bitflip_curves.png", "snake_training.md"]),
    "report bitflip": (["ber_torchrl.report", "bitflip"], ["bitflip_table.md"]),
    "report snake": (["ber_torchrl.report", "snake"], ["fig6_fixed_target.png", "report.rrd"]),
}


@pytest.mark.parametrize("tool", HELP)
def test_help_is_for_users(tool):
    command, writes = HELP[tool]
    result = subprocess.run(
        [sys.executable, "-m", *command, "--help"], capture_output=True, text=True, cwd=ROOT
    )
    text = result.stdout
    assert result.returncode == 0 and text.startswith(f"usage: python -m {' '.join(command)}")
    for markup in ("``", ":class:", ":func:", ":mod:", "Over ~300 lines"):
        assert markup not in text
    assert "finished" in text and "runs" in text  # what it reads
    assert all(name in text for name in writes)  # what it writes
    assert f"  python -m {' '.join(command)} " in text  # an example


def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


#: A run file damaged by hand or cut short, and the start of the line that names it.
DAMAGED_FILES = {
    "checkpoint cut short": (
        lambda run: _truncate(run / "checkpoint.pt"),
        "checkpoint.pt: unreadable (",
    ),
    "config.yaml broken": (
        lambda run: (run / "config.yaml").write_text("algo: [\n"),
        "config.yaml: unreadable (",
    ),
    "config.yaml empty": (
        lambda run: (run / "config.yaml").write_text(""),
        "config.yaml: not a run's config (no algo)",
    ),
}


@pytest.mark.parametrize("kind", DAMAGED_FILES)
def test_a_damaged_run_file_is_refused_in_one_line_before_any_table(runs, tmp_path, capsys, kind):
    damage, says = DAMAGED_FILES[kind]
    run = copy_run(runs["ber", 0], tmp_path / "damaged")
    damage(run)
    out = tmp_path / "out"
    assert main([str(run), "--out", str(out), "--targets", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {run}/{says}") and err.count("\n") == 1
    assert not out.exists()
