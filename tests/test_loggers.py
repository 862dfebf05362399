"""TorchRL's loggers beside metrics.csv: what they hold, read back, and how a resume appends."""

import csv

import pytest

from ber_torchrl.command_line import check_command_line
from ber_torchrl.config import ConfigError
from ber_torchrl.config import loggers as logger_keys
from ber_torchrl.runlog.loggers import open_loggers, wandb_mode
from ber_torchrl.training import train
from tests.cli import files, train_cli

SMALL = ("algo=dqn", "task.n_bits=3", "eval_episodes=0", "rerun.enabled=false")


def _success(run_dir):
    """metrics.csv's success per epoch, as (epoch, success) pairs."""
    with (run_dir / "metrics.csv").open() as f:
        return [(int(row["epoch"]), float(row["success"])) for row in csv.DictReader(f)]


def _event_success(run_dir):
    """The TensorBoard event files' ``train/success``, (step, value) pairs as TensorBoard
    shows them."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir / "loggers" / "tensorboard"))
    events.Reload()
    return [(event.step, event.value) for event in events.Scalars("train/success")]


def _csv_success(run_dir):
    """TorchRL's CSV logger's ``train/success``, (step, value) pairs in file order."""
    path = run_dir / "loggers" / "csv" / "scalars" / "train" / "success.csv"
    steps = [line.split(",") for line in path.read_text().splitlines()]
    return [(int(step), float(value)) for step, value in steps]


def _run(config_factory, run_dir, *overrides, resume=False):
    train(config_factory(*SMALL, *overrides), run_dir, "bitflip-dqn-seed0", resume=resume)


def test_tensorboard_events_hold_the_success_of_each_epoch_of_metrics_csv(tmp_path, config_factory):
    pytest.importorskip("tensorboard")
    _run(config_factory, tmp_path, "epochs=12", "logger=tensorboard")
    assert _event_success(tmp_path) == _success(tmp_path)
    assert len(_success(tmp_path)) == 12


def test_resume_continues_the_tensorboard_log_over_a_killed_sessions_extra_epochs(
    tmp_path, config_factory
):
    pytest.importorskip("tensorboard")
    from torch.utils.tensorboard import SummaryWriter

    _run(config_factory, tmp_path, "epochs=8", "logger=tensorboard")
    killed = SummaryWriter(str(tmp_path / "loggers" / "tensorboard"))  # past the checkpoint
    for step in (8, 9, 10):
        killed.add_scalar("train/success", 0.5, step)
    killed.close()
    result = train_cli(None, f"resume={tmp_path}", "epochs=14")  # its config.yaml's logger
    assert result.returncode == 0, result.stderr[-2000:]
    assert len(list((tmp_path / "loggers" / "tensorboard").iterdir())) == 3  # appended
    assert _event_success(tmp_path) == _success(tmp_path)


def test_a_resume_appends_to_the_csv_logger_each_epoch_once(tmp_path, config_factory):
    _run(config_factory, tmp_path, "epochs=8", "logger=csv")
    path = tmp_path / "loggers" / "csv" / "scalars" / "train" / "success.csv"
    with path.open("a") as f:
        f.write("8,0.5\n9,0.5\n")  # a killed session's epochs past its checkpoint
    _run(config_factory, tmp_path, "epochs=14", "logger=csv", resume=True)
    assert _csv_success(tmp_path) == _success(tmp_path)
    assert [epoch for epoch, _ in _success(tmp_path)] == list(range(14))


def test_wandb_with_no_account_logs_offline_and_a_resume_continues_the_same_run(
    tmp_path, config_factory, monkeypatch
):
    pytest.importorskip("wandb")
    for name in ("WANDB_MODE", "WANDB_API_KEY"):
        monkeypatch.delenv(name, raising=False)
    for name in ("WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
        monkeypatch.setenv(name, str(tmp_path / "home" / name))
    run_dir = tmp_path / "run"
    _run(config_factory, run_dir, "epochs=4", "logger=wandb")
    _run(config_factory, run_dir, "epochs=6", "logger=wandb", resume=True)
    # one offline folder per session; W&B suffixes a folder's name when two share a second
    pieces = sorted((run_dir / "loggers" / "wandb").glob("offline-run-*/run-*.wandb"))
    run_ids = {piece.stem.removeprefix("run-") for piece in pieces}
    assert len(pieces) == 2 and len(run_ids) == 1
    assert run_ids.pop().startswith("bitflip-dqn-seed0-")  # the run's recording id


@pytest.mark.parametrize(
    "mode, environ, expected",
    [
        ("auto", {}, "offline"),
        ("auto", {"WANDB_API_KEY": "k"}, "online"),
        ("auto", {"WANDB_MODE": "disabled", "WANDB_API_KEY": "k"}, None),
        ("offline", {"WANDB_API_KEY": "k"}, "offline"),
    ],
)
def test_wandb_mode_is_offline_unless_a_key_or_wandb_mode_says_otherwise(mode, environ, expected):
    assert wandb_mode(mode, environ) == expected


def test_a_missing_logger_package_is_one_line_naming_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(logger_keys.LOGGER_PACKAGES, "tensorboard", "no_such_package_here")
    extra = r'pip install -e "\.\[loggers\]"$'
    with pytest.raises(ConfigError, match=r"^logger: tensorboard needs .*; its extra: " + extra):
        check_command_line(["logger=[csv,tensorboard]", f"hydra.run.dir={tmp_path}/run"])
    assert not (tmp_path / "run").exists()


def test_a_discarded_resume_leaves_the_logs_as_they_were(tmp_path):
    pytest.importorskip("tensorboard")
    names = ["csv", "tensorboard"]
    first = open_loggers(names, tmp_path, "run", "run-1")
    for epoch in range(3):
        first.log_epoch(epoch, {"success": 1.0})
    first.close()
    before = files(tmp_path)
    resumed = open_loggers(names, tmp_path, "run", "run-1", start_epoch=3)
    resumed.log_epoch(3, {"success": 0.0})
    resumed.discard()
    assert files(tmp_path) == before
