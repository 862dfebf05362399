"""docs/own_env.md as a user follows it: its env, in a module outside the package, and its
task yaml, in a conf folder of the user's own, train with BER through train.py."""

import json
import os
import re
import shlex

import pytest

from tests.cli import ROOT, metrics, train_cli

PAGE = ROOT / "docs" / "own_env.md"
FOLDER = "my_env"  # the page's folder for the user's files


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", PAGE.read_text(), re.S)


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    """The page's python and yaml blocks, each in the file its first line names."""
    root = tmp_path_factory.mktemp("user")
    for block in _blocks("python") + _blocks("yaml"):
        path = re.match(rf"# ({FOLDER}/[\w/.]+?)(:|\s|$)", block).group(1)
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(block)
    return root / FOLDER


def test_the_pages_env_meets_torchrls_spec_check_and_the_contract(user_folder, monkeypatch):
    from torchrl.envs.utils import check_env_specs

    from ber_torchrl.envs.reversible import check_reversible

    monkeypatch.syspath_prepend(str(user_folder))
    from point_mass import PointMassEnv

    env = PointMassEnv(batch_size=[4])
    env.set_seed(0)
    check_env_specs(env)
    assert check_reversible(env) is env


def test_the_pages_command_trains_its_env_with_ber_to_90_percent(user_folder, tmp_path):
    (command,) = _blocks("bash")
    words = shlex.split(command.replace(FOLDER, str(user_folder)))
    assignments = dict(word.split("=", 1) for word in words[: words.index("python")])
    overrides = words[words.index("train.py") + 1 :]
    env = {**os.environ, **assignments, "PYTHONDONTWRITEBYTECODE": "1"}
    result = train_cli(tmp_path, *overrides, "eval_episodes=10", "threads=1", env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["epochs_to_90"] is not None and summary["epochs_to_90"] <= 100
    assert "backward_trials" in metrics(tmp_path)[-1]  # BER's own figures: BER ran
