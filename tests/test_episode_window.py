"""The paper's window of training success is the last 50 episodes, whatever task.num_envs."""

import csv
import json

import numpy as np
import pytest

from ber_torchrl.checkpoint import upgrade_loop
from ber_torchrl.episodes import (
    EPISODE_WINDOW,
    SUCCESSES_COLUMN,
    extend_window,
    first_episode_reaching,
    parse_successes,
    success_string,
)
from tests.cli import train_cli


def _epochwise(successes: np.ndarray, num_envs: int) -> tuple[list[float], int | None]:
    window, reached = [], None
    for start in range(0, len(successes), num_envs):
        epoch = successes[start : start + num_envs]
        window, reached = extend_window(window, epoch, start, reached)
    return window, reached


@pytest.mark.parametrize("num_envs", [1, 3, 8])
def test_the_loops_window_and_the_reports_find_the_same_episode(num_envs):
    rng = np.random.default_rng(num_envs)
    successes = (rng.random(400) < np.linspace(0.3, 1.0, 400)).astype(float)
    window, reached = _epochwise(successes, num_envs)
    assert reached == first_episode_reaching(successes, 0.9) is not None
    assert window == list(successes[-EPISODE_WINDOW:])


def test_the_level_is_reached_inside_an_epoch_at_its_exact_episode():
    # 10 failures, then successes: 45 of the 50 episodes ending at episode 55 (episodes 6-55),
    # the 7th of epoch 7 of 8 episodes; seven whole epochs (56 episodes) would say episode 64
    successes = np.r_[np.zeros(10), np.ones(70)]
    assert first_episode_reaching(successes, 0.9) == 55
    assert _epochwise(successes, 8)[1] == 55


def test_fewer_than_50_episodes_never_reach_the_level():
    assert first_episode_reaching(np.ones(49), 0.9) is None
    assert extend_window([], [1.0] * 49, 0, None)[1] is None


def test_an_epochs_successes_read_back_as_written():
    assert parse_successes(success_string([1.0, 0.0, 0.0, 1.0])) == [1.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="0s and 1s"):
        parse_successes("0.5")


def test_an_old_checkpoints_epoch_fractions_become_the_episodes_of_their_epochs():
    loop = {"epoch": 9, "successes": [0.5, 1.0], "epochs_to_90": 8}
    upgraded = upgrade_loop(loop, num_envs=4)
    assert upgraded["window"] == [0.5] * 4 + [1.0] * 4 and "successes" not in upgraded
    assert upgraded["episodes_to_90"] == 36  # the last episode of epoch 8 (from 0)


def test_a_run_records_each_episode_and_reports_the_exact_episode_to_90(tmp_path):
    overrides = ["task.n_bits=2", "task.num_envs=3", "epochs=40", "eval_episodes=0", "threads=1"]
    assert train_cli(tmp_path, *overrides).returncode == 0
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert all(len(row[SUCCESSES_COLUMN]) == 3 for row in rows)
    successes = np.array([s for row in rows for s in parse_successes(row[SUCCESSES_COLUMN])])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["episodes_to_90"] == first_episode_reaching(successes, 0.9) is not None
    assert summary["epochs_to_90"] == (summary["episodes_to_90"] - 1) // 3
    assert float(rows[-1]["success_mean50"]) == pytest.approx(successes[-50:].mean())


OLD_METRICS = "epoch,success,success_mean50\n0,0.5,0.5\n1,1.0,0.75\n2,1.0,0.8\n"


def _resumed_logger(run_dir):
    from ber_torchrl.runlog import RunLogger

    (run_dir / "metrics.csv").write_text(OLD_METRICS)
    logger = RunLogger(run_dir, 4, "run", rerun_enabled=False, show_progress=False, start_epoch=2)
    logger.log_epoch({"epoch": 2, "success": 0.5, "success_mean50": 0.7, SUCCESSES_COLUMN: "10"})
    return logger


def test_a_run_resumed_by_this_version_gains_the_column_with_its_older_rows_empty(tmp_path):
    _resumed_logger(tmp_path).close()
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row[SUCCESSES_COLUMN] for row in rows] == ["", "", "10"]


def test_a_failed_resume_that_gained_the_column_leaves_the_checkpoints_rows_as_they_were(
    tmp_path,
):
    _resumed_logger(tmp_path).discard()  # epoch 2's row was written after the checkpoint
    assert (tmp_path / "metrics.csv").read_text() == OLD_METRICS.rsplit("2,", 1)[0]
