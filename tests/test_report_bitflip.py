"""The bit-flip report: moving windows, epochs to 90 %, and the files it writes."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from ber_torchrl.evaluation.runs import Run
from ber_torchrl.report.__main__ import _parser, main
from ber_torchrl.report.runs import episodes_to_reach, epochs_to_reach, moving_average
from ber_torchrl.training import train
from tests.fakes import drawn_figures


def test_moving_average_is_the_trailing_mean():
    np.testing.assert_allclose(moving_average(np.array([0, 2, 4, 6.0]), 2), [0, 1, 3, 5])


def test_epochs_to_reach_needs_a_full_window():
    success = np.array([1, 1, 0, 1, 1, 1.0])
    assert epochs_to_reach(success, 0.9, 3) == 5 and epochs_to_reach(success, 1.1, 3) is None


@pytest.mark.parametrize("num_envs, episodes", [(1, 145), (8, 152), (25, 150)])
def test_episodes_to_reach_windows_50_episodes_of_any_batch(num_envs, episodes):
    # Success turns to 1 after the first 100 episodes (in the epoch that holds episode 101):
    # the moving mean over ⌈50 / B⌉ epochs (>= 50 episodes) must then reach 90 %.
    per_epoch = np.zeros(200)
    per_epoch[100 // num_envs :] = 1.0
    run = Run(None, OmegaConf.create({"task": {"num_envs": num_envs}}), {"success": per_epoch}, {})
    assert episodes_to_reach(run, 0.9) == episodes
    assert episodes_to_reach(run, 1.1) is None


@pytest.fixture(scope="module")
def runs(tmp_path_factory, config_factory):
    root = tmp_path_factory.mktemp("bitflip_runs")
    for algo in ("dqn", "ber"):
        for seed in (0, 1):
            overrides = (f"algo={algo}", f"seed={seed}", "task.n_bits=3", "epochs=4")
            config = config_factory(*overrides, "eval_episodes=2", "rerun.enabled=false")
            train(config, root / f"{algo}{seed}")
    return root


def test_report_writes_curves_and_a_row_per_setting(runs, tmp_path):
    with drawn_figures() as drawn:
        assert main(["bitflip", str(runs), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "bitflip_curves.png").is_file()
    # One return and one success curve per setting, over the runs' 4 epochs.
    curves = drawn["bitflip_curves.png"]["lines"]
    assert sorted(curves) == ["ber (2 seeds)", "dqn (2 seeds)"]
    assert all(
        len(ys) == 2 and all(len(y) == 4 and np.isfinite(y).all() for y in ys)
        for ys in curves.values()
    )
    with (tmp_path / "bitflip_table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["n_bits"], r["algo"], r["seeds"]) for r in rows] == [
        ("3", "ber", "2"),
        ("3", "dqn", "2"),
    ]
    with (tmp_path / "bitflip_runs.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 4


def test_report_of_a_folder_without_runs_is_a_one_line_error(tmp_path, capsys):
    assert main(["bitflip", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.startswith("error: no finished runs")


def _copy(run, to):
    to.mkdir()
    for path in run.glob("*.*"):
        (to / path.name).write_bytes(path.read_bytes())
    return to


def test_report_of_runs_of_another_task_is_a_one_line_error(runs, tmp_path, capsys):
    run = _copy(runs / "dqn0", tmp_path / "snake_run")
    config = run / "config.yaml"
    config.write_text(config.read_text().replace("name: bitflip", "name: fixed_target"))
    assert main(["bitflip", str(run), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.splitlines()[-1].startswith("error: no finished bitflip runs")


@pytest.mark.parametrize(
    ("summary", "message"),
    [
        ("{not json", "not valid JSON ("),
        ("[1, 2]", "holds a list, not an object of fields"),
        ("{}", "epochs is missing"),
        ('{"epochs": "4"}', 'epochs is "4" (a string), not an integer'),
    ],
)
def test_corrupted_summary_is_a_one_line_error(runs, tmp_path, capsys, summary, message):
    run = _copy(runs / "dqn0", tmp_path / "corrupt")
    (run / "summary.json").write_text(summary)
    assert main(["bitflip", str(run), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {run}/summary.json: {message}") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_summary_of_other_epochs_than_the_config_is_refused(runs, tmp_path, capsys):
    run = _copy(runs / "dqn0", tmp_path / "other_epochs")
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**summary, "epochs": 5}))
    assert main(["bitflip", str(runs), str(run), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {run}/summary.json: epochs is 5 but config.yaml says 4; "
        "the run's summary is damaged — rerun or remove it\n"
    )
    assert not (tmp_path / "out").exists()


def test_out_may_come_before_or_after_the_study():
    for argv in (["--out", "x", "bitflip", "r"], ["bitflip", "r", "--out", "x"]):
        args = _parser().parse_args(argv)
        assert (args.study, args.runs, args.out) == ("bitflip", [Path("r")], Path("x"))
    assert _parser().parse_args(["snake", "r"]).out == Path("report")
