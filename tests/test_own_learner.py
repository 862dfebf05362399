"""docs/own_learner.md as a user follows it: its learner and replay, in a module outside the
package, and its algo yaml, in a conf folder of the user's own, train through train.py, and
a bad key of theirs stops the run with one line naming it."""

import json
import os
import re
import shlex

import pytest
import yaml

from tests.cli import ROOT, train_cli

PAGE = ROOT / "docs" / "own_learner.md"
FOLDER = "my_learner"  # the page's folder for the user's files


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


def _as_written(user_folder) -> tuple[list[str], dict[str, str]]:
    """The page's training command: its overrides, and its ``VAR=value`` words as the env."""
    (command,) = _blocks("bash")
    words = shlex.split(command.replace(FOLDER, str(user_folder)))
    assignments = dict(word.split("=", 1) for word in words[: words.index("python")])
    env = {**os.environ, **assignments, "PYTHONDONTWRITEBYTECODE": "1"}
    return words[words.index("train.py") + 1 :], env


@pytest.fixture(scope="module")
def trained(user_folder, tmp_path_factory):
    """The page's training command run as written: its run directory."""
    run_dir = tmp_path_factory.mktemp("run")
    overrides, env = _as_written(user_folder)
    result = train_cli(run_dir, *overrides, "eval_episodes=10", env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir


@pytest.mark.slow  # 200 epochs of the 4-bit flip
def test_the_pages_learner_and_replay_train_the_bit_flip_to_90_percent(trained):
    saved = yaml.safe_load((trained / "config.yaml").read_text())["algo"]
    assert saved["learner"]["_target_"] == "plain_dqn.make_plain_dqn"
    assert saved["replay"] == {"_target_": "plain_dqn.recent", "window": 500}
    summary = json.loads((trained / "summary.json").read_text())
    assert summary["epochs_to_90"] is not None


@pytest.mark.parametrize(
    "override, said",
    [
        ("+algo.learner.epsilon=0.1", "algo.learner.epsilon: not an argument of"),
        (
            "algo.learner._target_=plain_dqn.make_plain_dq",
            "algo.learner._target_: module 'plain_dqn' has no callable 'make_plain_dq'",
        ),
        ("algo.replay._target_=nosuch.recent", "algo.replay._target_: cannot import"),
        ("algo.base=dqn", "algo.base: set with algo.learner"),
    ],
)
def test_a_bad_key_of_ones_own_stops_the_run_in_one_line_naming_it(
    user_folder, tmp_path, override, said
):
    overrides, env = _as_written(user_folder)
    result = train_cli(tmp_path / "run", *overrides, override, env=env)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert result.stderr.startswith(f"error: {said}")
    assert not (tmp_path / "run").exists()
