"""Nothing lost, nothing silent: checkpoints, resume, determinism and guarded numerics."""

import json
import math
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest
import torch
from omegaconf import OmegaConf

from ber_torchrl import checkpoint
from ber_torchrl.algorithm import NumericsError
from ber_torchrl.build import env_from_config, learner_from_config, replay_from_config
from ber_torchrl.checkpoint import CheckpointError, LoopState, read_checkpoint
from ber_torchrl.run_directory import write_marker
from ber_torchrl.training import train
from tests.cli import ROOT, RUN, files, killed_after, metrics, train_cli


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("finished")
    result = train_cli(run_dir, "algo=ber", *RUN)
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir


@pytest.mark.parametrize("algo", ["ber", "ber_her"])
def test_killed_run_resumed_from_its_directory_alone_ends_as_the_uninterrupted_run(
    tmp_path, finished_run, algo
):
    reference = finished_run
    if algo != "ber":
        reference = tmp_path / "reference"
        assert train_cli(reference, f"algo={algo}", *RUN).returncode == 0
    run_dir = tmp_path / "killed"
    process = killed_after(run_dir, 22, f"algo={algo}", *RUN)
    assert not (run_dir / "summary.json").exists()
    result = train_cli(run_dir, f"resume={run_dir}")
    assert result.returncode == 0, result.stderr[-2000:]
    took_over, start = result.stdout.splitlines()[:2]
    owner = f"PID {process.pid} on {socket.gethostname()}"
    assert took_over == f"note: {run_dir} was locked by {owner}, no longer running; taken over"
    assert start.startswith(f"train: {algo} on bitflip, seed 0, epochs ")
    resumed = metrics(run_dir)
    assert [int(row["epoch"]) for row in resumed] == list(range(40))  # each epoch once
    assert resumed == metrics(reference)


def test_same_config_and_seed_give_identicalmetrics(tmp_path, config_factory):
    config = config_factory("algo=ber_her", *RUN[:2], "eval_episodes=0", "rerun.enabled=false")
    train(config, tmp_path / "a")
    train(config, tmp_path / "b")
    assert metrics(tmp_path / "a") == metrics(tmp_path / "b")


def test_finished_run_directory_is_refused_without_resume_or_overwrite(finished_run):
    before = files(finished_run)
    result = train_cli(finished_run, "algo=ber", *RUN)
    assert result.returncode == 2 and "already holds a finished run" in result.stderr
    assert files(finished_run) == before


def test_resume_of_a_finished_run_does_nothing(finished_run):
    before = files(finished_run)
    result = train_cli(finished_run, "algo=ber", *RUN, "resume=auto")
    assert result.returncode == 0 and "finished already" in result.stdout
    assert files(finished_run) == before


def test_resume_refuses_an_override_that_changes_the_run(tmp_path, finished_run):
    run_dir = _stopped_copy(tmp_path, finished_run)
    before = files(run_dir)
    result = train_cli(run_dir, f"resume={run_dir}", "algo.lr=0.5")
    assert result.returncode == 2 and result.stderr.startswith("error: algo.lr: the run in")
    assert files(run_dir) == before


def test_resume_with_more_epochs_extends_the_run_and_its_summary(tmp_path, finished_run):
    run_dir = _stopped_copy(tmp_path, finished_run, keep_summary=True)
    result = train_cli(run_dir, f"resume={run_dir}", "epochs=45")
    assert result.returncode == 0, result.stderr[-2000:]
    assert [int(row["epoch"]) for row in metrics(run_dir)] == list(range(45))
    assert json.loads((run_dir / "summary.json").read_text())["epochs"] == 45


def test_a_run_resumes_on_torchrls_public_path_with_the_same_numbers(tmp_path, finished_run):
    """``algo.fast=false``, the way round a TorchRL upgrade that breaks an internal, may be
    given to a run that was stopped with the fast path."""
    fast, public = (_stopped_copy(tmp_path / name, finished_run, True) for name in "ab")
    assert train_cli(fast, f"resume={fast}", "epochs=45").returncode == 0
    result = train_cli(public, f"resume={public}", "epochs=45", "algo.fast=false")
    assert result.returncode == 0, result.stderr[-2000:]
    assert OmegaConf.load(public / "config.yaml").algo.fast is False
    assert metrics(public) == metrics(fast) and len(metrics(public)) == 45


def test_resume_with_fewer_epochs_is_refused(tmp_path, finished_run):
    run_dir = _stopped_copy(tmp_path, finished_run, keep_summary=True)
    result = train_cli(run_dir, f"resume={run_dir}", "epochs=20")
    assert result.returncode == 2 and result.stderr.startswith("error: epochs: the run in")


def test_a_run_saved_with_the_paper_schedule_name_resumes(tmp_path, finished_run):
    """Runs saved before the schedules moved to conf/ named theirs ``paper``."""
    run_dir = tmp_path / "old"
    shutil.copytree(finished_run, run_dir)
    saved = OmegaConf.load(run_dir / "config.yaml")
    saved.algo.ber.schedule.name = "paper"
    OmegaConf.save(saved, run_dir / "config.yaml")
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    state["identity"]["algo"]["ber"]["schedule"]["name"] = "paper"
    torch.save(state, run_dir / "checkpoint.pt")
    result = train_cli(run_dir, f"resume={run_dir}", "epochs=45")
    assert result.returncode == 0, result.stderr[-2000:]
    assert metrics(run_dir)[:40] == metrics(finished_run) and len(metrics(run_dir)) == 45


def test_a_checkpoint_saved_before_a_key_became_resumable_resumes(tmp_path, finished_run):
    """``eval_every`` and ``reproducible`` were part of a checkpoint's identity when added."""
    run_dir = _stopped_copy(tmp_path, finished_run)
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    state["identity"].update(eval_every=0, reproducible=False)
    torch.save(state, run_dir / "checkpoint.pt")
    result = train_cli(run_dir, f"resume={run_dir}")
    assert result.returncode == 0, result.stderr[-2000:]
    assert metrics(run_dir) == metrics(finished_run)


def test_a_run_saved_under_an_older_key_name_resumes_given_the_new_name(tmp_path, finished_run):
    """``algo.ber.backward_draws`` was saved as ``backward_replay``: the override is compared
    with the upgraded config, not refused as a change."""
    run_dir = tmp_path / "old"
    shutil.copytree(finished_run, run_dir)
    yaml = run_dir / "config.yaml"
    yaml.write_text(yaml.read_text().replace("backward_draws:", "backward_replay:"))
    result = train_cli(run_dir, f"resume={run_dir}", "algo.ber.backward_draws=true")
    assert result.returncode == 0 and "finished already" in result.stdout, result.stderr[-2000:]


def test_resume_auto_over_a_run_without_checkpoint_says_it_starts_afresh(tmp_path):
    run_dir = tmp_path / "early"
    run_dir.mkdir()
    write_marker(run_dir)  # a run's, killed before its first checkpoint
    (run_dir / "metrics.csv").write_text("epoch\n0\n")
    (run_dir / "run.rrd").write_bytes(b"old")
    result = train_cli(run_dir, *RUN[:1], "epochs=2", "eval_episodes=0", "resume=auto")
    assert result.returncode == 0
    assert result.stdout.startswith("note: it had no checkpoint to resume: removed the earlier")
    assert "metrics.csv" in result.stdout.splitlines()[0]


def _stopped_copy(tmp_path, finished_run, keep_summary=False):
    """A copy of the finished run; without its summary, a run stopped at its last epoch."""
    run_dir = tmp_path / "copy"
    run_dir.mkdir(parents=True)
    for name, data in files(finished_run).items():
        (run_dir / name).parent.mkdir(exist_ok=True)
        (run_dir / name).write_bytes(data)
    if not keep_summary:
        (run_dir / "summary.json").unlink()
    return run_dir


@pytest.mark.parametrize(
    "override, key",
    [
        ("algo=dqn", "algo.name"),
        ("algo.hidden_sizes=[64]", "algo.hidden_sizes"),
        ("task.n_bits=4", "task.n_bits"),
    ],
)
def test_mismatched_run_is_refused_and_left_untouched(tmp_path, finished_run, override, key):
    run_dir = _stopped_copy(tmp_path, finished_run)
    before = files(run_dir)
    result = train_cli(run_dir, "algo=ber", *RUN, override, f"resume={run_dir}")
    assert result.returncode == 2 and key in result.stderr
    assert files(run_dir) == before


def test_a_truncated_checkpoint_is_refused_and_the_run_left_untouched(tmp_path, finished_run):
    run_dir = _stopped_copy(tmp_path, finished_run)
    checkpoint = run_dir / "checkpoint.pt"
    checkpoint.write_bytes(checkpoint.read_bytes()[: checkpoint.stat().st_size // 2])
    before = files(run_dir)
    result = train_cli(None, f"resume={run_dir}")
    assert result.returncode == 2 and "unreadable checkpoint" in result.stderr
    assert "Traceback" not in result.stderr and files(run_dir) == before


def test_checkpoint_is_written_atomically(tmp_path, finished_run, config_factory, monkeypatch):
    # A write that dies half-way (disk full, a kill) leaves the last checkpoint whole.
    config = config_factory("algo=ber", *RUN)
    (tmp_path / "checkpoint.pt").write_bytes((finished_run / "checkpoint.pt").read_bytes())
    env = env_from_config(config.task, config.task.num_envs, config.seed)
    learner = learner_from_config(env, config.algo, config.epochs)
    replay = replay_from_config(env, config.algo, config.seed)

    def dies_half_way(state, f):
        f.write(b"half a checkpoint")
        raise OSError("no space left on device")

    monkeypatch.setattr(checkpoint.torch, "save", dies_half_way)
    with pytest.raises(OSError, match="no space"):
        checkpoint.save_checkpoint(tmp_path, config, LoopState(), learner, replay, env)
    state = read_checkpoint(tmp_path, config)
    assert state["loop"]["epoch"] == 40 and state["replay"]["backward_replay"]["data"] is not None
    assert not (tmp_path / "checkpoint.tmp").exists()


def test_missing_checkpoint_names_the_directory(tmp_path, config_factory):
    with pytest.raises(CheckpointError, match="no checkpoint.pt"):
        read_checkpoint(tmp_path, config_factory())


def test_resume_of_a_missing_run_is_refused_without_creating_it(tmp_path):
    missing = tmp_path / "no_such_run"
    result = subprocess.run(
        [sys.executable, "train.py", f"resume={missing}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2 and not missing.exists()
    assert (
        result.stderr.strip() == f"error: resume: {missing} holds no checkpoint.pt to resume from"
    )


def test_non_finite_observation_stops_the_run_naming_epoch_and_quantity(
    tmp_path, config_factory, monkeypatch
):
    import ber_torchrl.envs.bitflip as bitflip

    monkeypatch.setattr(
        bitflip,
        "bitflip_policy_input",
        lambda s, g: torch.full((*s.shape[:-1], 2 * s.shape[-1]), math.nan),
    )
    with pytest.raises(NumericsError, match="epoch 0: non-finite observation"):
        train(config_factory(*RUN[:1], "rerun.enabled=false"), tmp_path)


def test_non_finite_loss_stops_the_run_naming_epoch_and_quantity(
    tmp_path, config_factory, monkeypatch
):
    from ber_torchrl.learners.base import Learner

    monkeypatch.setattr(Learner, "update", lambda self, batch: {"loss": torch.tensor(math.inf)})
    with pytest.raises(NumericsError, match="epoch 1: non-finite loss"):
        train(config_factory(*RUN[:1], "rerun.enabled=false"), tmp_path)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stop_checkpoints_at_an_epoch_boundary_and_says_how_to_continue(
    tmp_path, config_factory, sig, code
):
    run_dir = tmp_path / "stopped"
    process = train_cli(run_dir, "algo=ber", *RUN, "checkpoint_every=1000", wait=False)
    rows = run_dir / "metrics.csv"
    while not (rows.is_file() and len(rows.read_text().splitlines()) > 5):
        assert process.poll() is None, "the run ended before it could be stopped"
        time.sleep(0.05)
    process.send_signal(sig)
    out, err = process.communicate(timeout=120)
    assert process.returncode == code, err[-2000:]
    state = read_checkpoint(run_dir, config_factory("algo=ber", *RUN))
    epoch = state["loop"]["epoch"]
    assert epoch == len(metrics(run_dir)) < 40
    assert not (run_dir / "summary.json").exists()
    assert out.splitlines()[-1] == (
        f"stopped at epoch {epoch}, checkpoint written; continue with "
        f"`python train.py resume={run_dir}`"
    )
    assert "Traceback" not in err


def test_checkpoints_are_written_by_time_as_well_as_by_epoch(tmp_path, config_factory, monkeypatch):
    import ber_torchrl.training as training

    written = []
    monkeypatch.setattr(training, "save_checkpoint", lambda *args: written.append(args[2].epoch))
    config = config_factory(
        *RUN[:1], "epochs=3", "eval_episodes=0", "rerun.enabled=false", "checkpoint_minutes=1e-9"
    )
    train(config, tmp_path)
    assert written == [1, 2, 3, 3]  # every epoch (time is up each time), and at the end


def test_resumed_td3_keeps_the_phase_of_its_delayed_policy_update(tmp_path, config_factory):
    # 3 updates per epoch and a delay of 2: the phase after an epoch is odd, not 0.
    run = ["algo=td3", "task=fixed_target", "task.target=[0,0.1]", "task.num_envs=2"]
    run += ["task.max_steps=4"]
    run += ["algo.updates_per_epoch=3", "algo.warmup_epochs=1", "eval_episodes=0"]
    run += ["rerun.enabled=false"]
    train(config_factory(*run, "epochs=4"), tmp_path / "whole", "whole")
    train(config_factory(*run, "epochs=2"), tmp_path / "split", "split")
    train(config_factory(*run, "epochs=4"), tmp_path / "split", "split", resume=True)
    assert metrics(tmp_path / "split") == metrics(tmp_path / "whole")
