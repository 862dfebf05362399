"""Counterfactual branches: ``train.py branch=<run dir> branch_epoch=N <overrides>``."""

import csv
import shutil

import pytest
from omegaconf import OmegaConf

from ber_torchrl.branch import first_difference
from ber_torchrl.saved_config import upgrade_saved
from tests.cli import finished_run, metrics, train_cli

PARENT = ["algo=ber", "task.n_bits=3", "epochs=8", "eval_episodes=0", "threads=1"]


@pytest.fixture(scope="module")
def parent(tmp_path_factory):
    return finished_run(tmp_path_factory.mktemp("parent"), *PARENT)


def branch(parent, run_dir, epoch, *overrides):
    result = train_cli(run_dir, f"branch={parent}", f"branch_epoch={epoch}", *overrides)
    assert result.returncode == 0, result.stderr[-2000:]
    return metrics(run_dir)


def test_branch_without_overrides_is_its_parent(tmp_path, parent):
    assert branch(parent, tmp_path / "same", 4) == metrics(parent)


def test_branch_equals_its_parent_before_its_epoch_and_differs_after(tmp_path, parent):
    rows = branch(parent, tmp_path / "lr", 4, "algo.lr=0.01")
    assert rows[:4] == metrics(parent)[:4]
    assert all(
        new["loss"] != old["loss"] for new, old in zip(rows[4:], metrics(parent)[4:], strict=True)
    )


def test_shorter_branch_sees_its_parents_schedules(tmp_path, parent):
    assert branch(parent, tmp_path / "short", 3, "epochs=6") == metrics(parent)[:6]


def test_placebo_branch_differs_after_its_epoch_only(tmp_path, parent):
    rows = branch(parent, tmp_path / "placebo", 4, "branch_seed=1")
    assert rows[:4] == metrics(parent)[:4] and rows[4:] != metrics(parent)[4:]


def test_branch_may_change_what_the_task_pays(tmp_path):
    snake = ["algo=ber", "task=random_target", "task.num_envs=2", "task.max_steps=3", "epochs=4"]
    parent = tmp_path / "parent"
    assert train_cli(parent, *snake, "eval_episodes=0", "threads=1").returncode == 0
    rows = branch(parent, tmp_path / "w2", 2, "task.w_2=-0.5")
    assert rows[:2] == metrics(parent)[:2] and rows[2]["return"] != metrics(parent)[2]["return"]


def test_branch_overrides_a_key_its_parent_saved_under_an_older_name(tmp_path, parent):
    old = tmp_path / "old"
    shutil.copytree(parent, old)
    yaml = old / "config.yaml"
    yaml.write_text(yaml.read_text().replace("backward_draws:", "backward_replay:"))
    rows = branch(old, tmp_path / "b", 4, "algo.ber.backward_draws=false")
    assert OmegaConf.load(tmp_path / "b" / "config.yaml").algo.ber.backward_draws is False
    assert rows[:4] == metrics(parent)[:4] and rows[4:] != metrics(parent)[4:]


def test_snake_branch_takes_the_new_back_step_key_over_the_old_one(tmp_path):
    snake = ["algo=ber", "task=random_target", "task.num_envs=2", "task.max_steps=3", "epochs=4"]
    parent = tmp_path / "parent"
    assert train_cli(parent, *snake, "eval_episodes=0", "algo.ber.back_step=paper").returncode == 0
    branch(parent, tmp_path / "exact", 2, "task.back_step=exact")
    saved = OmegaConf.load(tmp_path / "exact" / "config.yaml")
    assert (saved.task.back_step, saved.algo.ber.back_step) == ("exact", None)


def test_branch_records_its_parent_and_epoch(tmp_path, parent):
    branch(parent, tmp_path / "b", 3, "algo.lr=0.01")
    saved = OmegaConf.load(tmp_path / "b" / "config.yaml")
    assert (saved.branch, saved.branch_epoch, saved.algo.lr) == (str(parent), 3, 0.01)


def test_branch_of_a_branch_replays_both(tmp_path, parent):
    first = branch(parent, tmp_path / "b1", 3, "algo.lr=0.01")
    assert branch(tmp_path / "b1", tmp_path / "b2", 6) == first


def test_finished_branch_resumes_as_any_run(tmp_path, parent):
    branch(parent, tmp_path / "b", 4)
    result = train_cli(tmp_path / "b", f"branch={parent}", "branch_epoch=4", "resume=auto")
    assert result.returncode == 0 and "finished already" in result.stdout


def _spoil(run_dir, epoch, column, value):
    path = run_dir / "metrics.csv"
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    rows[epoch][column] = value
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_branch_of_a_parent_it_cannot_replay_stops_naming_the_epoch(tmp_path, parent):
    other = tmp_path / "other"
    shutil.copytree(parent, other)
    _spoil(other, 2, "loss", "0.5")
    result = train_cli(tmp_path / "b", f"branch={other}", "branch_epoch=4")
    assert result.returncode == 7
    assert (
        result.stderr.strip()
        .splitlines()[-1]
        .startswith(
            f"error: branch: the replay of {other} differs from it at epoch 2, loss: parent '0.5'"
        )
    )


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["branch={missing}", "branch_epoch=2"], "branch: {missing} holds no run"),
        (["branch={parent}", "branch_epoch=9"], "branch_epoch: {parent} ran 8 epochs"),
        (["branch={parent}", "branch_epoch=0"], "branch_epoch: must be >= 1"),
        (["branch={parent}"], "branch_epoch: required with branch"),
        (["branch_epoch=2"], "branch_epoch: set only with branch"),
        (["branch={parent}", "branch_epoch=2", "seed=1"], "seed: a branch keeps its parent's"),
        (["branch={parent}", "branch_epoch=2", "task.n_bits=4"], "task.n_bits: a branch keeps"),
        (["branch={parent}", "branch_epoch=2", "algo=dqn"], "algo.name: a branch keeps"),
        (["branch={parent}", "branch_epoch=8"], "epochs: the branch ends at epoch 8"),
    ],
)
def test_bad_branch_is_one_line_before_any_directory(tmp_path, parent, overrides, message):
    run_dir = tmp_path / "branch"
    names = {"parent": parent, "missing": tmp_path / "missing"}
    result = train_cli(run_dir, *(o.format(**names) for o in overrides))
    assert result.returncode == 2
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith(f"error: {message.format(**names)}")
    assert not run_dir.exists()


def test_branch_over_its_own_parent_is_refused_and_the_parent_kept(parent):
    before = metrics(parent)
    result = train_cli(parent, f"branch={parent}", "branch_epoch=2", "overwrite=true")
    assert result.returncode == 2 and "is the branch's own directory" in result.stderr
    assert metrics(parent) == before


def _metrics_file(run_dir, losses):
    run_dir.mkdir()
    rows = "".join(f"{epoch},{loss},{epoch}.0\n" for epoch, loss in enumerate(losses))
    (run_dir / "metrics.csv").write_text("epoch,loss,wall_s\n" + rows)
    return run_dir


def test_replays_agree_on_nan_and_on_the_wall_clock_not_on_a_value(tmp_path):
    parent = _metrics_file(tmp_path / "parent", ["nan", "0.25", "0.5"])
    replay = _metrics_file(tmp_path / "replay", ["NaN", "0.250", "0.75"])
    (replay / "metrics.csv").write_text(
        (replay / "metrics.csv").read_text().replace(".0\n", ".5\n")
    )
    assert first_difference(parent, replay, 2) is None
    assert first_difference(parent, replay, 3) == "epoch 2, loss: parent '0.5', replay '0.75'"


def test_runs_saved_before_branches_are_not_branches():
    saved = upgrade_saved({"algo": {}})
    assert (saved["branch"], saved["branch_epoch"]) == (None, None)
