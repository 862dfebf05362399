"""The evaluation package is a floor below the tools: it imports none of them, nor the
training loop, and it asks no controller which kind it is."""

import re
import subprocess
import sys

from tests.cli import ROOT

PACKAGE = ROOT / "ber_torchrl" / "evaluation"
#: What ``ber_torchrl.evaluation`` must not load: the tools built on it and the training loop.
ABOVE = (
    "ber_torchrl.report",
    "ber_torchrl.evaluate",
    "ber_torchrl.archive",
    "ber_torchrl.training",
    "ber_torchrl.launch",
)


def test_the_evaluation_package_loads_no_tool_and_not_the_training_loop():
    modules = sorted(f"ber_torchrl.evaluation.{path.stem}" for path in PACKAGE.glob("[!_]*.py"))
    probe = (
        "import importlib, sys\n"
        f"for name in {modules!r}:\n"
        "    importlib.import_module(name)\n"
        f"print([m for a in {ABOVE!r} for m in sys.modules if m == a or m.startswith(a + '.')])\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert len(modules) >= 6 and result.stdout.splitlines()[-1] == "[]"


def test_no_controller_is_asked_its_kind():
    kind_check = re.compile(r"isinstance\([^)]*(Controller|Planner|PLANNER)")
    found = [
        f"{path.name}:{number}"
        for path in sorted(PACKAGE.glob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if kind_check.search(line)
    ]
    assert found == []
