"""What the docs commit runs as written on any machine: no absolute path of the machine that
made them."""

import re
import subprocess

from tests.cli import ROOT

#: An absolute path into a machine's own folders (the docs use repository-relative ones).
ABSOLUTE = re.compile(r"(?<![\w.~])/(work|root|home|tmp|Users|mnt|scratch)/")


def test_the_docs_and_the_readme_name_no_absolute_machine_path():
    listed = subprocess.run(
        ["git", "ls-files", "README.md", "docs"], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    found = [
        f"{name}:{number}"
        for name in listed
        if name.endswith((".md", ".csv", ".txt", ".yaml", ".json"))
        for number, line in enumerate((ROOT / name).read_text().splitlines(), 1)
        if ABSOLUTE.search(line)
    ]
    assert found == [], f"{len(found)} lines, the first {found[:5]}"


def test_the_absolute_path_check_finds_one():
    assert ABSOLUTE.search("| /work/runs/paper/random_target/ber/seed0 |")
    assert not ABSOLUTE.search("bash sweeps/paper_budget.sh runs/paper_budget")
