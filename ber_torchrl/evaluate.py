"""python -m ber_torchrl.evaluate <snake run or sweep dirs> --out DIR: the paper's Table I.

Soft snake runs only (the bit flip's figures come from ``python -m ber_torchrl.report``).

The test protocol of Sec. III-C: N targets drawn once from the whole half ring (from
``--seed``, the same for every controller), one batched greedy trial per trained controller,
then per algorithm the average velocity ΔL_0 / t_ep, average distance (mean ΔL_t / ΔL_0),
average deflection (mean Δθ_r) and success rate, averaged over targets and seeds (± std over
seeds). Writes ``table1_<task>.md`` / ``.csv`` per training task, ``per_run.csv``,
``per_target.csv``, success by target angle and ``statistics_<task>.md`` (95 % intervals of the
success rates; BER against each baseline on the same targets, ``evaluation.statistics``).
Beside the learners, each table has a ``planner`` column: the ceiling of the task,
:class:`ber_torchrl.evaluation.snake_planner.GreedyPlanner` with the simulator as its model, on
the same targets and robot (``--no-planner`` leaves it out). ``--help`` says all this for users
(``DESCRIPTION``). This module is the command line; the protocol and its tables are
``ber_torchrl.evaluation``'s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DESCRIPTION = """\
Test trained soft-snake controllers by the paper's protocol (Sec. III-C) and
write its Table I.

Reads finished snake runs: run directories (config.yaml, summary.json, and
checkpoint.pt or an archived policy.pt), or folders holding them such as a
sweep's output, where runs not finished yet are left out with a note. Every
controller gets one greedy episode to each of the same test targets, drawn once
from the whole half ring (--targets, --seed); so does the planner, a greedy
search through the simulator that marks the task's ceiling (--no-planner leaves
it out). Bit-flip runs are reported by python -m ber_torchrl.report instead.

Writes into --out, per training task: table1_<task>.md and .csv (average
velocity, distance, deflection and success rate per algorithm, mean ± std over
seeds), success_by_angle_<task>.md and .csv, and statistics_<task>.md (95 %
intervals of the success rates, BER against each baseline); and per_run.csv and
per_target.csv over all runs. A run whose summary.json is damaged, or a named
run that has not finished, stops the command with a one-line error (exit status
2) before anything is written."""

EXAMPLES = """\
examples:
  python -m ber_torchrl.evaluate runs/paper_budget --out evaluation
  python -m ber_torchrl.evaluate docs/results/snake/paper_budget/runs \\
      --out evaluation --targets 50 --seed 0"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ber_torchrl.evaluate",
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("runs", nargs="+", type=Path, help="snake run or sweep directories")
    parser.add_argument(
        "--out", type=Path, default=Path("evaluation"), help="output directory (default evaluation)"
    )
    parser.add_argument("--targets", type=int, default=50, help="test targets (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the test targets (default 0)")
    parser.add_argument(
        "--no-planner", action="store_true", help="leave out the planner (the task's ceiling)"
    )
    parser.add_argument(
        "--snapshot",
        type=int,
        metavar="EPOCH",
        help="test the networks each run had before EPOCH (snapshots/), not its final ones",
    )
    return parser


if __name__ == "__main__":
    _parser().parse_args()  # --help and bad arguments are answered before torch loads

from ber_torchrl.evaluation.runs import RunError
from ber_torchrl.evaluation.study import evaluate_runs


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.targets < 1:
        parser.error(f"--targets must be >= 1, got {args.targets}")
    try:
        written = evaluate_runs(
            args.runs,
            args.out,
            args.targets,
            args.seed,
            planner=not args.no_planner,
            snapshot=args.snapshot,
        )
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
