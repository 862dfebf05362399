"""The layout keeps its promises: the config stays at the edge, the imports go down the
floors and never in a circle, and modules stay small."""

import ast
import graphlib
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ber_torchrl"
LOWER_FLOORS = ("envs", "learners", "replay", "transforms", "algorithm.py")
#: The floors from the bottom, by module prefix below the package (the longest prefix wins);
#: every other module (the run machinery, the tools) is on the top floor. A module imports
#: from its own floor or a lower one, so the helpers at the bottom import only each other.
FLOORS = (
    ("lazy", "episodes", "_torchrl_internals"),
    ("envs.physics",),
    ("envs",),
    ("transforms",),
    ("replay",),
    ("learners",),
    ("algorithm", "trials"),
)


def _imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            modules.add(node.module)
    return modules


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _import_graph(type_checking: bool) -> dict[str, set[str]]:
    """Each module of the package -> the package's modules it imports, at its top or inside
    a function (``from a import b`` counts as importing ``a.b`` where that is a module);
    the imports under ``if TYPE_CHECKING`` only if ``type_checking``."""
    paths = {_module_name(path): path for path in PACKAGE.rglob("*.py")}

    def imported(node: ast.AST) -> set[str]:
        if _is_type_checking(node) and not type_checking:
            return set().union(*map(imported, node.orelse))
        if isinstance(node, ast.Import):
            names = {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported_names = (f"{node.module}.{alias.name}" for alias in node.names)
            names = {name if name in paths else node.module for name in imported_names}
        else:
            names = set()
        return (names & paths.keys()).union(*map(imported, ast.iter_child_nodes(node)))

    return {name: imported(ast.parse(path.read_text())) for name, path in paths.items()}


def _floor(module: str) -> int:
    relative = module.removeprefix(PACKAGE.name + ".")
    matches = [
        (len(prefix), floor)
        for floor, prefixes in enumerate(FLOORS)
        for prefix in prefixes
        if relative == prefix or relative.startswith(prefix + ".")
    ]
    return max(matches)[1] if matches else len(FLOORS)


def test_every_import_goes_to_its_own_floor_or_a_lower_one():
    arrows_up = [
        f"{module} -> {imported}"
        for module, imports in _import_graph(type_checking=True).items()
        for imported in sorted(imports)
        if _floor(imported) > _floor(module)
    ]
    assert arrows_up == []


def test_no_module_of_the_package_imports_itself_through_others():
    try:
        graphlib.TopologicalSorter(_import_graph(type_checking=False)).prepare()
    except graphlib.CycleError as error:
        pytest.fail("import cycle: " + " -> ".join(error.args[1]))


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
