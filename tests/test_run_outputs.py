"""A run writes its config, one metrics row per epoch, a summary and a Rerun recording."""

import csv
import json

import pytest

from ber_torchrl.logging.recording import recorded_entities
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


def test_progress_bar_is_quiet_when_stdout_is_not_a_terminal(run_dir, capsys, config_factory):
    train(config_factory("epochs=2", "task.n_bits=2", "eval_episodes=0"), run_dir / "quiet", "q")
    captured = capsys.readouterr()
    assert "epoch" not in captured.out and "epoch" not in captured.err
