"""The collapse study's branch table: each branch named by what it changed, beside its parent."""

import csv

import pytest

from ber_torchrl.report.collapse import report_collapse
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
