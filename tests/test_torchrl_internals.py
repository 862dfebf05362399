"""TorchRL's and tensordict's private names have one home: ``ber_torchrl/_torchrl_internals.py``.

A private name is one the two libraries' own sources define or set with a leading underscore
(``def _x``, ``obj._x = …``). Elsewhere in the package none may be imported, read or
overridden, save the hooks TorchRL documents for subclassing (:data:`HOOKS`).
"""

import ast
import importlib
import inspect
import re
from functools import cache
from pathlib import Path

import tensordict
import torchrl

PACKAGE = Path(__file__).resolve().parents[1] / "ber_torchrl"
HOME = PACKAGE / "_torchrl_internals.py"
LIBRARIES = ("torchrl", "tensordict")
#: The methods TorchRL asks a subclass to write: an env's, a transform's, a logger's.
HOOKS = {"_reset", "_step", "_set_seed", "_call", "_inv_call", "_apply_transform"}
HOOKS |= {"_create_experiment"}
#: Private names the package reads from gymnasium-robotics' Fetch envs, not from TorchRL
#: (``envs/goal_gym_maps.py``), which TorchRL's own sources happen to use too.
OTHER_LIBRARIES = {"_utils", "_mujoco"}


@cache
def library_private_names() -> frozenset[str]:
    defined = re.compile(r"(?:\bdef |\.)(_[a-z]\w*)")
    names = set()
    for library in (torchrl, tensordict):
        for path in Path(library.__file__).parent.rglob("*.py"):
            names |= set(defined.findall(path.read_text(errors="ignore")))
    return frozenset(names - HOOKS - OTHER_LIBRARIES)


def _modules() -> dict[Path, ast.Module]:
    paths = (p for p in PACKAGE.rglob("*.py") if p != HOME)
    return {path: ast.parse(path.read_text()) for path in paths}


def _own_names(trees) -> set[str]:
    """The names the package defines itself (its own attributes may share a library's)."""
    own = set()
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                own.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                own.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                own.add(node.id)
            elif isinstance(node, ast.arg):
                own.add(node.arg)
    return own


def _private_imports(tree: ast.Module) -> list[str]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            parts = node.module.split(".")
            if parts[0] in LIBRARIES:
                names = [alias.name for alias in node.names]
                found += [f"{node.module}.{n}" for n in [*parts, *names] if n.startswith("_")]
        elif isinstance(node, ast.Import):
            found += [
                alias.name
                for alias in node.names
                if alias.name.split(".")[0] in LIBRARIES and "._" in alias.name
            ]
    return found


def _private_reads(tree: ast.Module, private: frozenset[str], own: set[str]) -> list[str]:
    found = []
    for node in ast.walk(tree):
        name = None
        if isinstance(node, ast.Attribute):
            name = node.attr
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "id", None) in ("getattr", "hasattr", "setattr")
            and len(node.args) > 1
            and isinstance(node.args[1], ast.Constant)
        ):
            name = node.args[1].value
        if isinstance(name, str) and name in private and name not in own:
            found.append(f"{node.lineno}: {name}")
    return found


def test_no_module_but_the_home_imports_a_private_name_of_torchrl_or_tensordict():
    offenders = {
        str(path.relative_to(PACKAGE)): found
        for path, tree in _modules().items()
        if (found := _private_imports(tree))
    }
    assert offenders == {}


def test_no_module_but_the_home_reads_a_private_name_of_torchrl_or_tensordict():
    trees = _modules()
    private, own = library_private_names(), _own_names(trees.values())
    offenders = {
        str(path.relative_to(PACKAGE)): found
        for path, tree in trees.items()
        if (found := _private_reads(tree, private, own))
    }
    assert offenders == {}


def _library_subclasses():
    """The package's classes that derive from a TorchRL or tensordict class."""
    for path, tree in _modules().items():
        names = [node.name for node in tree.body if isinstance(node, ast.ClassDef)]
        if not names:
            continue
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        for name in names:
            cls = getattr(importlib.import_module(module), name)
            bases = [b for b in cls.__mro__[1:] if b.__module__.split(".")[0] in LIBRARIES]
            if bases:
                yield cls, bases


def test_the_packages_subclasses_of_torchrl_override_only_its_documented_hooks():
    overridden = {
        f"{cls.__module__}.{cls.__name__}.{name}"
        for cls, bases in _library_subclasses()
        for name, value in vars(cls).items()
        if inspect.isfunction(value)
        and name.startswith("_")
        and not name.startswith("__")
        and name not in HOOKS
        and any(name in vars(base) for base in bases)
    }
    assert overridden == set()


def test_the_homes_docstring_names_the_installed_versions_it_was_read_from():
    """An upgrade fails here until the home is read again against the new versions."""
    doc = ast.get_docstring(ast.parse(HOME.read_text()))
    assert f"torchrl {torchrl.__version__}" in doc
    assert f"tensordict {tensordict.__version__}" in doc
