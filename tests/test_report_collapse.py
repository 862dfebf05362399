"""The collapse study's branch table: each branch named by what it changed, beside its parent."""

import csv
from types import SimpleNamespace

import pytest
from omegaconf import OmegaConf

from ber_torchrl.report.collapse import report_collapse, variant
from tests.cli import train_cli

RUN = ["algo=ber", "task.n_bits=3", "eval_episodes=0", "threads=1", "rerun.enabled=false"]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    root = tmp_path_factory.mktemp("collapse")
    assert train_cli(root / "parent", *RUN, "epochs=8").returncode == 0
    for name, change in (("control", []), ("lr", ["algo.lr=0.01"]), ("placebo", ["branch_seed=3"])):
        branch = [f"branch={root / 'parent'}", "branch_epoch=4", *change]
        result = train_cli(root / "branches" / name, *branch)
        assert result.returncode == 0, result.stderr[-2000:]
    report_collapse([root / "branches"], root / "out", root=root)
    with (root / "out" / "collapse_branches.csv").open() as f:
        return {row["variant"]: row for row in csv.DictReader(f)}


def test_each_branch_is_named_by_what_it_changed(table):
    assert {row["parent"] for row in table.values()} == {"parent"}
    assert set(table) == {"parent as run", "control", "algo.lr=0.01", "branch_seed=3"}


def test_a_control_branch_does_after_its_epoch_what_its_parent_did(table):
    control, parent = table["control"], table["parent as run"]
    assert {k: v for k, v in control.items() if k != "variant"} == {
        k: v for k, v in parent.items() if k != "variant"
    }


def test_rows_count_the_episodes_after_the_branch_epoch(table):
    assert {row["epochs"] for row in table.values()} == {"4"}
    assert all(row["successes"].endswith("/4") for row in table.values())


def _run(ber: dict, task: dict) -> SimpleNamespace:
    """A run's config alone, which is all ``variant`` reads."""
    return SimpleNamespace(config=OmegaConf.create({"algo": {"ber": ber}, "task": task}))


def test_a_branch_setting_f_is_named_by_task_back_step_alone():
    # the branch clears algo.ber.back_step, f's older key, so that it does not set f back
    snake = {"name": "random_target", "schema": "snake"}
    parent = _run({"back_step": "paper"}, {**snake, "back_step": "paper"})
    branch = _run({"back_step": None}, {**snake, "back_step": "exact"})
    assert variant(branch, parent) == "task.back_step=exact"


def test_a_change_to_none_reads_as_hydra_spells_it():
    parent = _run({"distil_at": 100}, {"name": "bitflip", "schema": "bitflip"})
    branch = _run({"distil_at": None}, {"name": "bitflip", "schema": "bitflip"})
    assert variant(branch, parent) == "algo.ber.distil_at=null"
