"""docs/own_env.md as a user follows it: its env, in a module outside the package, and its
task yaml, in a conf folder of the user's own, train with BER through train.py, resume
without naming that folder again, and measure K with its own commands."""

import json
import os
import re
import shlex
import shutil
import subprocess
import sys

import pytest
import yaml

from ber_torchrl.config import TaskConfig
from tests.cli import ROOT, metrics, train_cli
from tests.devices import DEVICES

PAGE = ROOT / "docs" / "own_env.md"
FOLDER = "my_env"  # the page's folder for the user's files


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", PAGE.read_text(), re.S)


def _command(needle: str) -> str:
    (command,) = [block for block in _blocks("bash") if needle in block]
    return command


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    """The page's python and yaml blocks, each in the file its first line names."""
    root = tmp_path_factory.mktemp("user")
    for block in _blocks("python") + _blocks("yaml"):
        path = re.match(rf"# ({FOLDER}/[\w/.]+?)(:|\s|$)", block).group(1)
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(block)
    return root / FOLDER


def _run_as_written(command: str, user_folder, *extra: str) -> subprocess.CompletedProcess:
    """A bash block of the page, its ``VAR=value`` words as the environment, from the
    repository root with the page's folder where the user saved it."""
    words = shlex.split(command.replace(FOLDER, str(user_folder)))
    start = words.index("python")
    assignments = dict(word.split("=", 1) for word in words[:start])
    env = {**os.environ, **assignments, "PYTHONDONTWRITEBYTECODE": "1"}
    command = [sys.executable, *words[start + 1 :], *extra]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)


@pytest.mark.parametrize("device", DEVICES)
def test_the_pages_env_is_built_as_a_run_builds_it_and_meets_the_checks(
    user_folder, monkeypatch, device
):
    from torchrl.envs.utils import check_env_specs

    from ber_torchrl.build import env_from_config
    from ber_torchrl.envs.reversible import check_reversible

    monkeypatch.syspath_prepend(str(user_folder))
    task = yaml.safe_load((user_folder / "conf" / "task" / "point_mass.yaml").read_text())
    env = env_from_config(TaskConfig(**task), 4, seed=0, device=device)  # instantiate's device=
    assert env.device.type == device and env.batch_size == (4,)
    check_env_specs(env)
    assert check_reversible(env) is env


@pytest.fixture(scope="module")
def trained(user_folder, tmp_path_factory):
    """The page's training command run as written: its run directory."""
    run_dir = tmp_path_factory.mktemp("run")
    words = shlex.split(_command("train.py").replace(FOLDER, str(user_folder)))
    assignments = dict(word.split("=", 1) for word in words[: words.index("python")])
    overrides = words[words.index("train.py") + 1 :]
    env = {**os.environ, **assignments, "PYTHONDONTWRITEBYTECODE": "1"}
    result = train_cli(run_dir, *overrides, "eval_episodes=10", "threads=1", env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir, env


def test_the_pages_command_trains_its_env_with_ber_to_90_percent(trained):
    run_dir, _ = trained
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["epochs_to_90"] is not None and summary["epochs_to_90"] <= 100
    assert "backward_trials" in metrics(run_dir)[-1]  # BER's own figures: BER ran


def test_a_resume_finds_the_task_in_the_config_dir_the_run_was_made_with(trained, tmp_path):
    run_dir, env = trained
    resumed = tmp_path / "run"
    shutil.copytree(run_dir, resumed)
    epochs = json.loads((run_dir / "summary.json").read_text())["epochs"]
    result = train_cli(None, f"resume={resumed}", f"epochs={epochs + 1}", env=env)  # no folder
    assert result.returncode == 0, result.stderr[-2000:]
    assert len(metrics(resumed)) == epochs + 1


def test_a_resume_whose_config_dir_is_gone_names_it(trained, tmp_path):
    run_dir, env = trained
    resumed = tmp_path / "run"
    shutil.copytree(run_dir, resumed)
    saved = yaml.safe_load((resumed / "config.yaml").read_text())
    gone = tmp_path / "gone"
    saved["config_dir"] = str(gone)
    (resumed / "config.yaml").write_text(yaml.safe_dump(saved))
    result = train_cli(None, f"resume={resumed}", "epochs=500", env=env)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert result.stderr.startswith(f"error: resume: the task 'point_mass' of {resumed}")
    assert f"--config-dir {gone}" in result.stderr


def test_the_pages_reversibility_command_measures_k_with_its_config_dir(user_folder):
    result = _run_as_written(_command("reversibility"), user_folder)
    assert result.returncode == 0, result.stderr[-2000:]
    (said,) = re.findall(r"`(verdict, twins: .*?)`", PAGE.read_text())
    assert said in result.stdout


def test_reversibility_takes_the_trained_runs_policy(trained, user_folder):
    run_dir, _ = trained
    command = _command("reversibility").split(" --config-dir")[0]  # the task is the run's
    result = _run_as_written(command, user_folder, f"policy={run_dir}", "episodes=8")
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"the twins of 8 greedy ({run_dir}'s policy) episodes" in result.stdout
