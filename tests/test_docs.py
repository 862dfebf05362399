"""What the docs commit runs as written on any machine: no absolute path of the machine that
made them, and the errors they show are the program's."""

import re
import shlex
import subprocess
import sys

import pytest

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


def _shown_errors() -> list[tuple[str, str]]:
    """The ``$ python train.py …`` lines of the README and docs/ each followed by its
    ``error: …`` line."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    shown = []
    for page in pages:
        lines = page.read_text().splitlines()
        shown += [
            (command[len("$ python train.py ") :], answer)
            for command, answer in zip(lines, lines[1:], strict=False)
            if command.startswith("$ python train.py ") and answer.startswith("error: ")
        ]
    return shown


@pytest.mark.parametrize(("arguments", "shown"), _shown_errors())
def test_every_error_the_docs_show_is_the_programs(arguments, shown):
    result = subprocess.run(
        [sys.executable, "train.py", *shlex.split(arguments)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2 and result.stderr.splitlines() == [shown]


def test_the_docs_show_their_errors():
    assert len(_shown_errors()) >= 6


def test_every_relative_link_of_the_docs_is_a_file_of_the_repository():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    broken = [
        f"{page.relative_to(ROOT)}: {link}"
        for page in pages
        for link in re.findall(r"\]\(([^)#\s]+)\)", page.read_text())
        if not link.startswith(("http://", "https://")) and not (page.parent / link).exists()
    ]
    assert broken == []
