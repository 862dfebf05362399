"""Every failure a user can cause: one line, a documented exit code, the run directory as it was."""

import os
import re
import resource
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ber_torchrl.launch import Exit, holds_run, override_argument
from ber_torchrl.run_directory import LOCK_NAME, RunLock
from ber_torchrl.runlog.recording import recording_id
from tests.cli import ROOT, RUN, files, metrics, train_cli

LONG = [*RUN[:1], "epochs=100000", "checkpoint_every=10", "eval_episodes=0"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("finished") / "run"
    result = train_cli(run_dir, "algo=ber", *RUN, "snapshot_epochs=[0,20]")
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir


def _copy(finished_run, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished_run, run_dir)
    return run_dir


def _one_line(result, code):
    """The one ``error:`` line on stderr of a command that exited with ``code``."""
    assert result.returncode == code, result.stderr[-2000:]
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr[-2000:]
    return lines[0]


def _wait_for_rows(process, run_dir, rows):
    path = Path(run_dir) / "metrics.csv"
    while not (path.is_file() and len(path.read_text().splitlines()) > rows):
        assert process.poll() is None, process.communicate()[1][-2000:]
        time.sleep(0.05)


# -- Hydra's own parse and type errors, and sweeps -------------------------------------


@pytest.mark.parametrize(
    "override, line",
    [
        ("epochs=1.5", "error: epochs: must be an integer, got 1.5"),
        ("epochs=1e12", "error: epochs: must be an integer, got 1e12"),
        ("seed=abc", "error: seed: must be an integer, got abc"),
        ("rerun.enabled=maybe", "error: rerun.enabled: must be true or false, got maybe"),
        ("epoch=5", "error: epoch: not a config key (did you mean epochs?)"),
        ("task.nbits=3", "error: task.nbits: not a config key (did you mean task.n_bits?)"),
        (
            "algo=bre",
            "error: algo: no option 'bre' in conf/algo/ (did you mean ber?); one of ber, "
            "ber_distil, ber_handoff, ber_her, ber_her_handoff, ber_td3, ddpg, dqn, her, ppo, sac, "
            "td3",
        ),
        (
            "task.n_bits=[1",
            "error: task.n_bits=[1: not a valid override (no viable alternative at input '[1')",
        ),
    ],
)
def test_hydras_own_errors_are_one_line_with_exit_code_2_and_no_directory(tmp_path, override, line):
    run_dir = tmp_path / "run"
    assert _one_line(train_cli(run_dir, override), Exit.BAD_INPUT) == line
    assert not run_dir.exists()


def test_a_sweep_with_one_bad_value_stops_before_its_folder_naming_the_job(tmp_path):
    sweep = tmp_path / "sweep"
    command = [sys.executable, "train.py", "-m", "task.n_bits=3", "epochs=2", "algo.lr=0.001,-1"]
    result = subprocess.run(
        [*command, f"hydra.sweep.dir={sweep}"], cwd=ROOT, capture_output=True, text=True
    )
    assert _one_line(result, Exit.BAD_INPUT) == (
        "error: job 1 of the sweep (task.n_bits=3 epochs=2 algo.lr=-1): algo.lr: must be > 0, "
        "got -1.0"
    )
    assert not sweep.exists()


@pytest.mark.parametrize(
    "target, why",
    [("[1e9,1e9]", "beyond the 4.88 m the robot crawls in an episode"), ("[0,0]", "goal radius")],
)
def test_a_target_the_robot_cannot_reach_or_is_at_already_is_refused(tmp_path, target, why):
    run_dir = tmp_path / "run"
    result = train_cli(run_dir, "algo=ddpg", "task=fixed_target", f"task.target={target}")
    line = _one_line(result, Exit.BAD_INPUT)
    assert line.startswith("error: task.target: ") and why in line
    assert not run_dir.exists()


@pytest.mark.parametrize("where", ["under a file", "a name too long", "in /proc"])
def test_a_run_directory_that_cannot_be_made_is_one_line(tmp_path, where):
    (tmp_path / "file").write_text("")
    run_dir = {
        "under a file": tmp_path / "file" / "run",
        "a name too long": tmp_path / ("x" * 300),
        "in /proc": Path("/proc/ber_torchrl_test/run"),  # writable by permissions, for root
    }[where]
    line = _one_line(train_cli(run_dir, *RUN[:1]), Exit.BAD_INPUT)
    assert line.startswith(f"error: hydra.run.dir: {run_dir} cannot be made")


# -- a directory is a run only with the run's own marker -------------------------------


USERS_FILES = {"config.yaml": "mine: 1\n", "metrics.csv": "a,b\n1,2\n"}


@pytest.mark.parametrize("how", [[], ["overwrite=true"], ["resume=auto"]], ids=str)
def test_a_folder_of_the_users_own_files_is_no_run_and_nothing_of_it_is_deleted(tmp_path, how):
    for name, text in USERS_FILES.items():
        (tmp_path / name).write_text(text)
    line = _one_line(train_cli(tmp_path, *RUN[:1], "epochs=2", *how), Exit.BAD_INPUT)
    assert line == (
        f"error: {tmp_path} holds config.yaml, metrics.csv but no run.json: not a run's files, "
        "so neither resume nor overwrite=true touches them; give another hydra.run.dir or move "
        "them away"
    )
    assert files(tmp_path) == {name: text.encode() for name, text in USERS_FILES.items()}


def test_a_run_saved_before_the_marker_is_still_a_run(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    (run_dir / "run.json").unlink()  # as every run saved before it
    line = _one_line(train_cli(run_dir, "algo=ber", *RUN), Exit.BAD_INPUT)
    assert line.startswith(f"error: {run_dir} already holds a finished run; pass resume=auto")


def test_the_archived_runs_are_runs_without_a_marker():
    studies = sorted({p.parents[1] for p in (ROOT / "docs/results").rglob("runs/*/config.yaml")})
    for study in studies:
        run_dir = next(p.parent for p in sorted(study.rglob("config.yaml")))
        assert not (run_dir / "run.json").exists() and holds_run(run_dir), run_dir


# -- the keys that say how to launch ---------------------------------------------------


@pytest.mark.parametrize("key", ["resume", "branch", "hydra.run.dir"])
def test_an_empty_path_is_refused_naming_its_key(key):
    before = sorted(p.name for p in ROOT.iterdir())
    line = _one_line(train_cli(None, *RUN[:1], "epochs=2", f"{key}="), Exit.BAD_INPUT)
    assert line == f"error: {key}: an empty path; give a directory"
    assert sorted(p.name for p in ROOT.iterdir()) == before


@pytest.mark.parametrize(
    "given, line",
    [
        (["resume={run}", "overwrite=true"], "error: overwrite: contradicts resume={run} "),
        (["resume=auto", "overwrite=true"], "error: overwrite: contradicts resume=auto "),
        (["resume={run}", "branch={run}", "branch_epoch=2"], "error: branch: contradicts resume"),
    ],
    ids=["resume and overwrite", "resume=auto and overwrite", "resume and branch"],
)
def test_contradictory_keys_are_refused_and_the_run_left_as_it_was(
    tmp_path, finished_run, given, line
):
    run_dir = _copy(finished_run, tmp_path)
    before = files(run_dir)
    given = [g.format(run=run_dir) for g in given]
    assert _one_line(train_cli(run_dir, *given), Exit.BAD_INPUT).startswith(
        line.format(run=run_dir)
    )
    assert files(run_dir) == before


def test_more_threads_than_cpus_is_refused_before_any_directory(tmp_path):
    cpus = len(os.sched_getaffinity(0))
    line = _one_line(train_cli(tmp_path / "run", *RUN[:1], f"threads={cpus + 1}"), Exit.BAD_INPUT)
    assert line.startswith(f"error: threads: {cpus + 1} is more than the {cpus} CPUs")
    assert not (tmp_path / "run").exists()


def test_a_submitit_timeout_of_zero_minutes_is_refused_before_the_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    command = [sys.executable, "train.py", "-m", "hydra/launcher=submitit_local", *RUN[:1]]
    command += ["hydra.launcher.timeout_min=0", f"hydra.sweep.dir={sweep}"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    line = _one_line(result, Exit.BAD_INPUT)
    assert line.endswith("hydra.launcher.timeout_min: must be > 0, got 0") and not sweep.exists()


# -- a run's files missing or unreadable -----------------------------------------------


def test_a_resume_without_metrics_csv_names_it(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    (run_dir / "metrics.csv").unlink()
    before = files(run_dir)
    line = _one_line(train_cli(None, f"resume={run_dir}", "epochs=45"), Exit.BAD_INPUT)
    assert (
        line == f"error: {run_dir}/metrics.csv: missing; the run cannot be resumed without its rows"
    )
    assert files(run_dir) == before


@pytest.mark.parametrize(
    "text, says",
    [
        ("algo: [\n", "config.yaml: unreadable (while parsing"),
        ("", "config.yaml: not a run's config"),
    ],
    ids=["broken", "empty"],
)
def test_a_resume_of_a_damaged_config_yaml_names_it(tmp_path, finished_run, text, says):
    run_dir = _copy(finished_run, tmp_path)
    (run_dir / "config.yaml").write_text(text)
    before = files(run_dir)
    line = _one_line(train_cli(None, f"resume={run_dir}", "epochs=45"), Exit.BAD_INPUT)
    assert line.startswith(f"error: {run_dir}/{says}")
    assert files(run_dir) == before


# -- one owner per run directory -------------------------------------------------------


@pytest.mark.parametrize("how", ["start", "resume", "overwrite"])
def test_a_running_runs_directory_is_refused_naming_its_owner(tmp_path, finished_run, how):
    run_dir = _copy(finished_run, tmp_path)
    command = {
        "start": (run_dir, "algo=ber", *RUN),
        "resume": (None, f"resume={run_dir}", "epochs=45"),
        "overwrite": (run_dir, "algo=ber", *RUN, "overwrite=true"),
    }[how]
    with RunLock(run_dir):  # this test is the live run
        before = files(run_dir)
        result = train_cli(*command)
        assert files(run_dir) == before
    line = _one_line(result, Exit.IN_USE)
    assert f"is in use by another run (PID {os.getpid()} on {socket.gethostname()})" in line


def test_two_runs_started_into_one_directory_leave_the_first_runs_files(tmp_path):
    run_dir = tmp_path / "run"
    first = train_cli(run_dir, *LONG, wait=False)
    _wait_for_rows(first, run_dir, 3)
    second = train_cli(run_dir, *LONG, "seed=1")
    assert f"(PID {first.pid} on" in _one_line(second, Exit.IN_USE)
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=120)
    assert first.returncode == 128 + signal.SIGTERM
    epochs = [int(row["epoch"]) for row in metrics(run_dir)]
    assert epochs == list(range(len(epochs)))
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["identity"]["seed"] == 0 and "seed: 0" in (run_dir / "config.yaml").read_text()
    assert not (run_dir / LOCK_NAME).exists()


# -- resume and extension are transactional --------------------------------------------


def _drop(*keys):
    def damage(state):
        part = state
        for key in keys[:-1]:
            part = part[key]
        del part[keys[-1]]

    return damage


def _drop_a_weight(state):
    del state["loss"][next(k for k in state["loss"] if k.endswith("weight"))]


@pytest.mark.parametrize(
    "damage, says",
    [
        (_drop("loss"), "the checkpoint has no `loss`"),
        (_drop("replay"), "the checkpoint has no `replay`"),
        (_drop("optimizer"), "the checkpoint has no `optimizer`"),
        (_drop("rng"), "the checkpoint has no `rng`"),
        (_drop("rng", "env"), "the checkpoint's `rng` is not the states of torch, numpy, env"),
        (lambda state: state.update(extra=1), "the checkpoint has an unknown part `extra`"),
        (_drop_a_weight, "the checkpoint's `loss` does not fit this run (Error(s) in loading"),
        (_drop("replay", "forward_replay"), "the checkpoint's `replay` does not fit this run"),
        (_drop("identity", "algo"), "the checkpoint's `identity` is not a run's settings"),
    ],
    ids=["loss", "replay", "optimizer", "rng", "rng.env", "extra", "weight", "R_f", "identity"],
)
def test_a_damaged_checkpoint_refuses_the_extension_and_leaves_the_run_as_it_was(
    tmp_path, finished_run, damage, says
):
    run_dir = _copy(finished_run, tmp_path)
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    damage(state)
    torch.save(state, run_dir / "checkpoint.pt")
    before = files(run_dir)
    line = _one_line(train_cli(None, f"resume={run_dir}", "epochs=45"), Exit.BAD_INPUT)
    assert says in line and line.endswith("; it was written by another version or damaged")
    assert files(run_dir) == before


def test_a_write_that_fails_leaves_the_finished_run_as_it_was_and_says_so(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    before = files(run_dir)
    limit = (run_dir / "checkpoint.pt").stat().st_size // 2  # a checkpoint cannot be written

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = train_cli(
        None, f"resume={run_dir}", "epochs=45", "rerun.enabled=false", preexec_fn=small_files
    )
    assert _one_line(result, Exit.WRITE_FAILED) == (
        f"error: could not write {run_dir}/checkpoint.tmp: File too large; its temporary file "
        "is removed, summary.json and config.yaml are as they were; the last checkpoint, "
        f"{run_dir}/checkpoint.pt, is at epoch 40"
    )
    assert files(run_dir) == before


def test_a_resume_on_a_read_only_file_system_is_a_write_failure(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    before = files(run_dir)
    read_only = (
        "import os; os.open = lambda p, *a, _open=os.open, **k: (_ for _ in ()).throw("
        "OSError(30, 'Read-only file system', str(p))) if str(p).endswith('run.lock') "
        "else _open(p, *a, **k)"
    )
    result = _train_with(read_only, run_dir, f"resume={run_dir}", "epochs=45")
    assert _one_line(result, Exit.WRITE_FAILED) == (
        f"error: could not write {run_dir}/run.lock: Read-only file system; nothing was written"
    )
    assert files(run_dir) == before


def test_a_file_size_limit_while_a_checkpoint_is_written_is_a_write_failure(tmp_path):
    def small_files():  # the first checkpoint (epoch 5) is cut short inside torch's writer
        resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))

    run_dir = tmp_path / "run"
    result = train_cli(run_dir, *RUN[:1], "epochs=5", "rerun.enabled=false", preexec_fn=small_files)
    assert _one_line(result, Exit.WRITE_FAILED) == (
        f"error: could not write {run_dir}/checkpoint.tmp: File too large; its temporary file is "
        "removed, no checkpoint yet"
    )


def test_overwrite_removes_only_the_runs_own_files_and_names_the_rest(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    foreign = ["run_colleague.rrd", "draft.tmp", "snapshots/epoch_best_manual.pt", "notes.txt"]
    for name in foreign:
        (run_dir / name).write_text(name)
    result = train_cli(run_dir, "algo=ber", *RUN[:1], "epochs=2", "overwrite=true")
    assert result.returncode == 0, result.stderr[-2000:]
    assert all((run_dir / name).read_text() == name for name in foreign)
    assert not (run_dir / "snapshots" / "epoch00020.pt").exists() and len(metrics(run_dir)) == 2
    note = result.stdout.splitlines()[0]
    assert "snapshots/epoch00020.pt" in note
    assert note.endswith(f"; kept {', '.join(sorted(foreign))} (not the run's)")


# -- failures inside a run -------------------------------------------------------------


def test_a_buffer_too_big_for_memory_past_the_launch_check_is_one_line(tmp_path):
    """The allocation's own failure, for a run the estimate (memory_check) lets through."""
    unchecked = "import ber_torchrl.command_line as c; c.check_memory = lambda config: None"
    args = (*RUN[:1], "epochs=2", f"algo.buffer_size={10**14}")
    result = _train_with(unchecked, tmp_path / "run", *args)
    line = _one_line(result, Exit.OUT_OF_MEMORY)
    assert line.startswith(f"error: out of memory at epoch 0 (algo.buffer_size={10**14},")


def _train_with(patch: str, run_dir, *overrides, wait=True):
    """train.py run with ``patch`` (Python, on ``ber_torchrl.training as t``) applied first."""
    code = (
        "import runpy, sys, time; import ber_torchrl.training as t; "
        f"{patch}; sys.argv = ['train.py', *sys.argv[1:]]; "
        "runpy.run_path('train.py', run_name='__main__')"
    )
    command = [sys.executable, "-c", code, *overrides, f"hydra.run.dir={run_dir}"]
    if not wait:
        return subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_a_bug_shows_its_traceback_after_a_checkpoint_and_its_own_exit_code(tmp_path):
    run_dir = tmp_path / "run"
    result = _train_with("t.log_episode = lambda *args: 1 / 0", run_dir, *RUN[:1], "epochs=5")
    assert result.returncode == Exit.BUG
    assert "Traceback" in result.stderr and "ZeroDivisionError" in result.stderr
    assert result.stderr.splitlines()[-1] == (
        "error: unexpected ZeroDivisionError in the run (a bug: please report it with the "
        f"traceback above); the last checkpoint, {run_dir}/checkpoint.pt, is at epoch 1"
    )
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["loop"]["epoch"] == 1 == len(metrics(run_dir))


def test_a_bug_in_a_resumed_run_keeps_the_rows_its_checkpoint_holds(tmp_path, finished_run):
    run_dir = _copy(finished_run, tmp_path)
    bug = "t.log_episode = lambda *args: 1 / 0"  # at the last epoch, 44
    result = _train_with(bug, run_dir, f"resume={run_dir}", "epochs=45")
    assert result.returncode == Exit.BUG, result.stderr[-2000:]
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["loop"]["epoch"] == 45 == len(metrics(run_dir))
    assert "epochs: 45" in (run_dir / "config.yaml").read_text()
    assert not (run_dir / "summary.json").exists()


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_during_start_up_leaves_no_directory_and_no_traceback(tmp_path, number):
    # start-up made to last a minute, so that the signal lands in it every time
    run_dir = tmp_path / "run"
    slow = (
        "make = t.build_parts; t.build_parts = lambda *a, **k: (time.sleep(60), make(*a, **k))[1]"
    )
    process = _train_with(slow, run_dir, *RUN[:1], wait=False)
    while not run_dir.exists():  # Hydra made it
        assert process.poll() is None, "the run ended before it could be stopped"
        time.sleep(0.01)
    process.send_signal(number)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + number
    assert err.strip() == "stopped during start-up; nothing was written"
    assert not run_dir.exists()


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_after_done_leaves_the_finished_run_and_exits_0(tmp_path, number):
    # the lock's release, after the done: line, made to last 3 s
    slow = (
        "import ber_torchrl.run_directory as rd; release = rd.RunLock.release; "
        "rd.RunLock.release = lambda self: (release(self), time.sleep(3))[0]"
    )
    run_dir = tmp_path / "run"
    process = _train_with(slow, run_dir, *RUN[:1], "epochs=2", "eval_episodes=0", wait=False)
    while not process.stdout.readline().startswith("done: "):
        assert process.poll() is None, process.communicate()[1][-2000:]
    process.send_signal(number)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0 and err == ""
    assert (run_dir / "summary.json").is_file()


# -- what a run tells its user, and its recording ---------------------------------------


def test_the_printed_resume_command_works_for_a_path_with_a_space_and_an_umlaut(tmp_path):
    run_dir = tmp_path / "my runs" / "lauf ü"
    where = shlex.split(override_argument("hydra.run.dir", str(run_dir)))[0]
    process = subprocess.Popen(
        [sys.executable, "train.py", *RUN[:1], "epochs=300", "eval_episodes=0", where],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_rows(process, run_dir, 3)
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 130
    command = re.fullmatch(r"stopped at epoch \d+, .* continue with `(.*)`", out.splitlines()[-1])[
        1
    ]
    assert command.startswith("python train.py ")
    python = shlex.quote(sys.executable)
    pasted = subprocess.run(
        command.replace("python", python, 1), shell=True, cwd=ROOT, capture_output=True, text=True
    )
    assert pasted.returncode == 0, pasted.stderr[-2000:]
    assert [int(row["epoch"]) for row in metrics(run_dir)] == list(range(300))


def test_each_run_has_its_own_recording_id_and_a_resumed_run_keeps_it(tmp_path, finished_run):
    other = tmp_path / "other"
    assert train_cli(other, "algo=ber", *RUN[:1], "epochs=2", "eval_episodes=0").returncode == 0
    assert recording_id(other / "run.rrd") != recording_id(finished_run / "run.rrd")
    run_dir = _copy(finished_run, tmp_path)
    assert train_cli(None, f"resume={run_dir}", "epochs=45").returncode == 0
    assert recording_id(run_dir / "run.resume40.rrd") == recording_id(run_dir / "run.rrd")


def test_the_readme_lists_every_exit_code():
    readme = (ROOT / "README.md").read_text()
    table = re.findall(r"^\| `(\d+)` \|", readme, flags=re.MULTILINE)
    codes = {str(int(code)) for code in Exit} | {"1", "130", "143"}  # 1: Python's own
    assert set(table) == codes
