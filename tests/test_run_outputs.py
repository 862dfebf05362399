"""A run writes its config, one metrics row per epoch, a summary and a Rerun recording."""

import csv
import json
import sys

import pytest

from ber_torchrl.checkpoint import snapshot_epochs, snapshot_path
from ber_torchrl.runlog.recording import recorded_entities
from ber_torchrl.training import train

EPOCHS = 12


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, config_factory):
    config = config_factory(
        f"epochs={EPOCHS}", "task.n_bits=3", "eval_episodes=5", "rerun.episode_every=5"
    )
    directory = tmp_path_factory.mktemp("run")
    train(config, directory, "test-run")
    return directory


def _rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_metrics_csv_has_one_row_per_epoch(run_dir):
    rows = _rows(run_dir / "metrics.csv")
    assert [int(row["epoch"]) for row in rows] == list(range(EPOCHS))


def test_metrics_csv_has_the_required_columns(run_dir):
    columns = set(_rows(run_dir / "metrics.csv")[0])
    assert {"epoch", "env_steps", "return", "success", "wall_s", "loss"} <= columns


def test_env_steps_accumulate(run_dir):
    steps = [int(row["env_steps"]) for row in _rows(run_dir / "metrics.csv")]
    assert steps == sorted(steps) and steps[0] >= 1


def test_summary_holds_the_final_figures(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["epochs"] == EPOCHS
    assert 0.0 <= summary["eval_success"] <= 1.0 and summary["wall_s"] > 0


def test_recording_holds_scalars_and_episode_states(run_dir):
    entities = recorded_entities(run_dir / "run.rrd")
    assert {"/train/return", "/train/success", "/train/loss", "/episode/states"} <= entities


def test_losses_are_empty_cells_during_warm_up(run_dir):
    rows = _rows(run_dir / "metrics.csv")
    assert rows[0]["loss"] == "" and float(rows[1]["loss"]) > 0


def test_progress_off_a_terminal_is_plain_lines_on_stdout(tmp_path, capsys, config_factory):
    config = config_factory("epochs=2", "task.n_bits=2", "eval_episodes=0", "progress_seconds=1e-9")
    train(config, tmp_path, "q")
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1].startswith("q: epoch 2/2 (100 %), ")
    assert "ETA" in captured.out and "success" in captured.out and captured.err == ""


def test_progress_at_a_terminal_is_a_bar_on_stderr(tmp_path, capsys, config_factory, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    config = config_factory("epochs=2", "task.n_bits=2", "eval_episodes=0", "progress_seconds=1e-9")
    train(config, tmp_path, "q")
    captured = capsys.readouterr()
    assert "2/2" in captured.err and "epoch/s" in captured.err and captured.out == ""


def test_snapshots_are_found_by_the_epochs_they_were_taken_before(tmp_path, config_factory):
    config = config_factory("epochs=3", "task.n_bits=2", "eval_episodes=0", "snapshot_epochs=[0,2]")
    train(config, tmp_path, "test-run")
    assert snapshot_epochs(tmp_path) == [0, 2]
    assert all(snapshot_path(tmp_path, epoch).is_file() for epoch in (0, 2))


def test_a_users_file_beside_the_snapshots_is_not_one_of_them(tmp_path, config_factory):
    config = config_factory("epochs=3", "task.n_bits=2", "eval_episodes=0", "snapshot_epochs=[0,2]")
    train(config, tmp_path, "test-run")
    (tmp_path / "snapshots" / "epoch_best_manual.pt").write_bytes(b"mine")  # overwrite keeps it
    assert snapshot_epochs(tmp_path) == [0, 2]
