"""The layout keeps its promises: the config stays at the edge, and modules stay small."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ber_torchrl"
LOWER_FLOORS = ("envs", "learners", "replay", "transforms", "algorithm.py")


def _imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            modules.add(node.module)
    return modules


def _modules(floor: Path) -> list[Path]:
    return [floor] if floor.is_file() else list(floor.rglob("*.py"))


@pytest.mark.parametrize("floor", LOWER_FLOORS)
def test_no_module_below_the_launcher_imports_the_config_schema(floor):
    offenders = [
        str(path.relative_to(PACKAGE))
        for path in _modules(PACKAGE / floor)
        if any(
            m == "ber_torchrl.config" or m.startswith("ber_torchrl.config.")
            for m in _imported_modules(path)
        )
    ]
    assert offenders == []


def test_no_module_of_the_package_is_over_400_lines():
    lengths = {
        str(p.relative_to(PACKAGE)): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")
    }
    assert {name: n for name, n in lengths.items() if n > 400} == {}


def test_the_config_and_the_launcher_load_without_torch():
    probe = (
        "import sys\n"
        "import ber_torchrl.command_line, ber_torchrl.config, ber_torchrl.launch\n"
        "from ber_torchrl.config import RobotConfig, SnakeTaskConfig\n"
        "RobotConfig(), SnakeTaskConfig()\n"
        "print('torch' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.stdout.split() == ["False"], result.stderr[-1000:]


def test_the_configs_robot_mirrors_the_physics_defaults():
    from dataclasses import fields

    from ber_torchrl.config import RobotConfig
    from ber_torchrl.envs.physics.params import PneumaticParams

    assert PneumaticParams.from_values(RobotConfig().env_arguments()) == PneumaticParams()
    mirrored = {f.name for f in fields(RobotConfig)} - {"wiring", "wirings"}
    assert mirrored == {f.name for f in fields(PneumaticParams)} - {"wiring", "gravity"}


def test_the_configs_snake_task_mirrors_the_envs_defaults():
    from dataclasses import asdict

    from ber_torchrl.config import SnakeTaskConfig
    from ber_torchrl.envs.snake_task import TASK_DEFAULTS

    config = asdict(SnakeTaskConfig())
    assert {key: config[key] for key in asdict(TASK_DEFAULTS)} == {
        **asdict(TASK_DEFAULTS),
        "target": list(TASK_DEFAULTS.target),
    }
