"""python -m ber_torchrl.archive <run or sweep dirs> --into DIR: keep what a finished run's
tables need, small enough to commit.

For each finished run at or below the given directories, ``DIR/<its path below the sweep
folder>/`` gets ``config.yaml``, ``metrics.csv``, ``summary.json``, ``origin.json`` (where it
was made, :mod:`ber_torchrl.origin`) and ``policy.pt`` (the final greedy policy's weights, a
few hundred kB, against the checkpoint's tens of MB of replays).
``python -m ber_torchrl.evaluate`` and ``report`` read such a directory as they read the run
itself, so Table I and Figs. 6, 8 and 9 can be rebuilt from the repository alone; Fig. 7
needs the snapshots, which stay with the run. A run already archived is left as it is, so
the command can be repeated while a study goes on.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

DESCRIPTION = """\
Keep what the tables of finished runs need, small enough to commit.

Reads finished runs: run directories (config.yaml, metrics.csv, summary.json and
checkpoint.pt), or folders holding them such as a sweep's output, where runs not
finished yet are left out with a note. For each run it writes the directory
INTO/<the run's path below the folder given> holding config.yaml, metrics.csv,
summary.json, origin.json and policy.pt (the final greedy policy's weights: a few hundred kB
against the checkpoint's tens of MB). python -m ber_torchrl.evaluate and
python -m ber_torchrl.report read an archived run as they read the run itself,
so Table I and Figs. 6, 8 and 9 can be rebuilt from the archive alone; Fig. 7
needs the runs' snapshots, which are not archived. A run already in the archive
is left as it is, so the command can be repeated while a study goes on. A run
whose summary.json is damaged stops the command with a one-line error (exit
status 2) before anything is archived."""

EXAMPLES = """\
example:
  python -m ber_torchrl.archive runs/paper_budget \\
      --into docs/results/snake/paper_budget/runs"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ber_torchrl.archive",
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("runs", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("--into", type=Path, required=True, help="the archive directory")
    return parser


if __name__ == "__main__":
    _parser().parse_args()  # --help and bad arguments are answered before torch loads

import torch  # noqa: E402

from ber_torchrl.checkpoint import POLICY_NAME  # noqa: E402
from ber_torchrl.evaluation.controllers import TrainedController, load_controller  # noqa: E402
from ber_torchrl.evaluation.runs import RunError, check_run_dir, finished_run_dirs  # noqa: E402
from ber_torchrl.origin import ORIGIN_NAME  # noqa: E402

COPIED = ("config.yaml", "metrics.csv", "summary.json")


def archive_run(controller: TrainedController, into: Path) -> None:
    """Archive one finished run, its networks loaded (``controller``), into ``into``."""
    run_dir = controller.path
    into.mkdir(parents=True, exist_ok=True)
    torch.save(controller.learner.policy.state_dict(), into / POLICY_NAME)
    if (run_dir / ORIGIN_NAME).is_file():  # runs made before origin.json have none
        shutil.copyfile(run_dir / ORIGIN_NAME, into / ORIGIN_NAME)
    for name in COPIED[::-1]:  # summary.json last: it marks the archive complete
        shutil.copyfile(run_dir / name, into / name)


def archive_runs(paths: list[Path], into: Path) -> list[Path]:
    """Archive the finished runs under ``paths``; the archive directories newly written.
    Every run is checked, its networks read, before any is archived; a run already archived
    (its ``summary.json`` there) is left as it is."""
    pairs = [
        (run_dir, into / (run_dir.relative_to(path) if run_dir != path else run_dir.name))
        for path in paths
        for run_dir in finished_run_dirs([path])
    ]
    for run_dir, _ in pairs:
        check_run_dir(run_dir)
        for name in COPIED:
            if not (run_dir / name).is_file():
                raise RunError(f"{run_dir}: no {name} (nothing to archive)")
    new = [
        (run_dir, target) for run_dir, target in pairs if not (target / "summary.json").is_file()
    ]
    controllers = [load_controller(run_dir, snake_only=False) for run_dir, _ in new]  # any task
    for controller, (_, target) in zip(controllers, new, strict=True):
        archive_run(controller, target)
    return [target for _, target in new]


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        written = archive_runs(args.runs, args.into)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for path in written:
        print(f"archived: {path}")
    print(f"done: {len(written)} run(s) newly archived into {args.into}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
