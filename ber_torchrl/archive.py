"""python -m ber_torchrl.archive <run or sweep dirs> --into DIR: keep what a finished run's
tables need, small enough to commit.

For each finished run at or below the given directories, ``DIR/<its path below the sweep
folder>/`` gets ``config.yaml``, ``metrics.csv``, ``summary.json`` and ``policy.pt`` (the
final greedy policy's weights, a few hundred kB, against the checkpoint's tens of MB of
replays). ``python -m ber_torchrl.evaluate`` and ``report`` read such a directory as they
read the run itself, so Table I and Figs. 6, 8 and 9 can be rebuilt from the repository
alone; Fig. 7 needs the snapshots, which stay with the run. A run already archived is left
as it is, so the command can be repeated while a study goes on.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ber_torchrl.archive", description=__doc__)
    parser.add_argument("runs", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("--into", type=Path, required=True, help="the archive directory")
    return parser


if __name__ == "__main__":
    _parser().parse_args()  # --help and bad arguments are answered before torch loads

import torch  # noqa: E402

from ber_torchrl.checkpoint import POLICY_NAME  # noqa: E402
from ber_torchrl.evaluate import load_controller  # noqa: E402
from ber_torchrl.report.runs import RunError, finished_run_dirs  # noqa: E402

COPIED = ("config.yaml", "metrics.csv", "summary.json")


def archive_run(run_dir: Path, into: Path) -> bool:
    """Archive one finished run into ``into``; False if it was already there."""
    if (into / "summary.json").is_file():
        return False
    controller = load_controller(run_dir)
    into.mkdir(parents=True, exist_ok=True)
    torch.save(controller.learner.policy.state_dict(), into / POLICY_NAME)
    for name in COPIED[::-1]:  # summary.json last: it marks the archive complete
        shutil.copyfile(run_dir / name, into / name)
    return True


def archive_runs(paths: list[Path], into: Path) -> list[Path]:
    """Archive the finished runs under ``paths``; the archive directories newly written."""
    written = []
    for path in paths:
        for run_dir in finished_run_dirs([path]):
            target = into / (run_dir.relative_to(path) if run_dir != path else run_dir.name)
            if archive_run(run_dir, target):
                written.append(target)
    return written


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
