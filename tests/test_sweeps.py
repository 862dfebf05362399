"""sweeps/snake.sh: a study that archives and commits each finished run continues from its
archive on a machine without the run directories."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARCHIVE = "docs/results/study/runs"  # where the paper's study keeps its runs, under the .gitignore
TINY = (
    "task.max_steps=4 task.target=[0,0.1] eval_episodes=1 rerun.enabled=false algo.warmup_epochs=0 "
    "algo.updates_per_epoch=2 algo.batch_size=8 algo.hidden_sizes=[16] progress_seconds=600"
)


@pytest.fixture
def repo(tmp_path):
    """A git repository holding the project's sweeps, conf and train.py."""
    copy = tmp_path / "repo"
    for name in ("sweeps", "conf"):
        shutil.copytree(ROOT / name, copy / name)
    for name in ("train.py", ".gitignore"):
        shutil.copy(ROOT / name, copy)
    for command in (["init", "-q"], ["add", "."], ["commit", "-qm", "start"]):
        subprocess.run(["git", *command], cwd=copy, check=True, env=_git_env())
    return copy


def _git_env() -> dict:
    identity = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t"}
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"  # this python
    return {
        **os.environ,
        **identity,
        "GIT_COMMITTER_EMAIL": "t@t",
        "PYTHONPATH": str(ROOT),
        "PATH": path,
    }


def _study(repo: Path, runs: Path, launcher: str = "", overrides: str = TINY, rc: int = 0) -> str:
    variables = {
        "EPOCHS": "2",
        "ENVS": "2",
        "TASKS": "fixed_target",
        "ALGOS": "ddpg",
        "SEEDS": "0 1",
        "SNAPSHOTS": "[0]",
        "OVERRIDES": overrides,
        "ARCHIVE": ARCHIVE,
        "COMMIT": "1",
        "LAUNCHER": launcher,
    }
    result = subprocess.run(
        ["bash", "sweeps/snake.sh", str(runs), "2"],
        cwd=repo,
        env={**_git_env(), **variables},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == rc, result.stderr[-2000:]
    return result.stdout


def _committed(repo: Path) -> list[str]:
    listing = subprocess.run(
        ["git", "ls-files", ARCHIVE], cwd=repo, capture_output=True, text=True, check=True
    )
    return sorted(listing.stdout.split())


def test_each_finished_run_is_archived_and_committed(repo, tmp_path):
    output = _study(repo, tmp_path / "runs")
    assert output.count("done fixed_target ddpg") == 2
    assert _committed(repo) == [
        f"{ARCHIVE}/fixed_target/ddpg/seed{seed}/{name}"
        for seed in (0, 1)
        for name in ("config.yaml", "metrics.csv", "origin.json", "policy.pt", "summary.json")
    ]


def test_a_rerun_without_the_run_directories_skips_the_archived_runs(repo, tmp_path):
    _study(repo, tmp_path / "runs")
    shutil.rmtree(tmp_path / "runs")  # the machine went away; the repository came back
    output = _study(repo, tmp_path / "runs")
    assert output.count("archived already: fixed_target ddpg") == 2 and "start" not in output
    assert not (tmp_path / "runs").exists()


def test_a_launcher_runs_the_study_as_one_multirun_and_archives_it(repo, tmp_path):
    _study(repo, tmp_path / "runs", launcher="submitit_local")
    assert len(_committed(repo)) == 10  # 2 runs × 5 files
    assert sorted(p.name for p in (tmp_path / "runs" / "fixed_target" / "ddpg").iterdir()) == [
        "seed0",
        "seed1",
    ]


def test_a_failed_run_fails_the_study_after_the_others_ran(repo, tmp_path):
    output = _study(repo, tmp_path / "runs", overrides=f"{TINY} algo.batch_size=0", rc=1)
    assert output.count("failed fixed_target ddpg") == 2 and "with failed runs" in output
    assert "batch_size" in (tmp_path / "runs" / "fixed_target" / "ddpg" / "seed0.log").read_text()
    assert _committed(repo) == []


def test_a_run_that_cannot_be_archived_fails_the_study(repo, tmp_path):
    blocker = repo / ARCHIVE / "fixed_target" / "ddpg"  # a file where the archive needs a folder
    blocker.parent.mkdir(parents=True)
    blocker.write_text("not a folder")
    output = _study(repo, tmp_path / "runs", rc=1)
    assert output.count("failed to archive fixed_target ddpg") == 2 and "with failed runs" in output
    assert "done fixed_target" not in output


def _preregistered(repo: Path, runs: Path) -> str:
    variables = {
        "PARTS": "snake",
        "SEEDS": "100",
        "ARMS": "ddpg ber",
        # a trailing blank, as an empty OVERRIDES leaves: each arm is still a run of its own
        "OVERRIDES": f"{TINY.replace('task.target=[0,0.1] ', '')} epochs=2 task.num_envs=2 ",
        "ARCHIVE": "docs/results/preregistered/runs",
    }
    result = subprocess.run(
        ["bash", "sweeps/preregistered.sh", str(runs), "2"],
        cwd=repo,
        env={**_git_env(), **variables},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return result.stdout


def test_the_preregistered_study_archives_each_arm_and_continues_from_its_archive(repo, tmp_path):
    output = _preregistered(repo, tmp_path / "runs")
    assert "done random_target ddpg seed=100" in output and "done random_target ber" in output
    shutil.rmtree(tmp_path / "runs")
    again = _preregistered(repo, tmp_path / "runs")
    assert again.count("archived already: random_target") == 2 and "start" not in again
