"""python -m ber_torchrl.report bitflip|snake|collapse|robotics|preregistered <run dirs>
[--out DIR]: figures and tables;
python -m ber_torchrl.report table1 <per_target.csv> [--out DIR]: Table I again, untested.

The figures themselves are made in ``report/bitflip.py`` and ``report/snake.py``, Table I in
``evaluation/study.py``; this module is their command line, which answers ``--help`` before
torch loads (``DESCRIPTIONS``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DESCRIPTION = """\
Draw the paper's figures and tables from finished training runs.

Reads finished runs: run directories (config.yaml, metrics.csv, summary.json),
archived or not, or folders holding them such as a sweep's output, where runs
not finished yet are left out with a note, and so are runs of the other study.
Writes PNG figures and markdown/CSV tables into --out: for bitflip
bitflip_curves.png and bitflip_table.md, for snake fig6_fixed_target.png to
fig9_<task>.png and snake_training.md, among others; the help of each study
(python -m ber_torchrl.report snake --help) lists its files. A run whose
summary.json is damaged stops the command with a one-line error (exit status 2)
before anything is written. table1 rebuilds python -m ber_torchrl.evaluate's
Table I and statistics from the per_target.csv it wrote, testing nothing."""

#: study: (one line for the list of studies, what its --help says, its examples)
STUDIES = {
    "bitflip": (
        "the bit-flip study (Fig. 2): learning curves and epochs to 90 %",
        """\
The bit-flip study (the paper's Fig. 2) from finished bit-flip runs (run
directories or folders holding them), grouped by the number of bits n and the
algorithm.

Writes into --out: bitflip_curves.png (return and success rate against epochs,
50-episode moving average, mean ± sample SD over seeds), bitflip_table.md and
.csv (per n and algorithm: the episodes to a moving success of 90 % over the
last 50, mean ± sample SD over the seeds that reached it, the test success, the
time taken) and bitflip_runs.csv (the same figures run by run).""",
        "python -m ber_torchrl.report bitflip runs/bitflip --out docs/results/bitflip",
    ),
    "snake": (
        "the soft-snake study (Figs. 6-9): curves, Q-maps, paths, training table",
        """\
The soft-snake study (the paper's Figs. 6-9) from finished snake runs (run
directories or folders holding them), grouped by training task and algorithm.

Writes into --out: fig6_fixed_target.png and fig8_random_target.png (return,
success rate, distance and deflection against episodes, mean ± sample SD over
seeds), fig7_<task>_seed<s>.png and .csv (the greatest Q-value over positions
around the target at each network snapshot, BER against DDPG), fig9_<task>.png
(the paths of each algorithm's median controller to three targets),
snake_training.md and .csv (the final training figures, the episodes to a
moving training success of 50 % and 90 % with their interquartile mean and
bootstrap interval over seeds, and the collapses), snake_runs.md and .csv (the
same run by run), snake_comparisons.md (BER against each algorithm over seeds,
with the Mann-Whitney test and the probability of improvement) and report.rrd
(every figure as a Rerun image).
Table I itself comes from python -m ber_torchrl.evaluate.""",
        "python -m ber_torchrl.report snake docs/results/snake/paper_budget/runs --out report",
    ),
    "table1": (
        "Table I and its statistics again from an evaluation's per_target.csv",
        """\
Table I, the success by angle and the statistics (statistics_<task>.md) of
python -m ber_torchrl.evaluate again, from the per_target.csv it wrote (the
figures of each controller's test episode to each target), without testing
anything: for a study whose runs or snapshots are gone, or after a change to
the statistics. The files given must share their targets. The preamble leaves
out evaluate's notes (the planner's time per episode, the snapshot tested).""",
        "python -m ber_torchrl.report table1 docs/results/snake --out docs/results/snake",
    ),
    "collapse": (
        "the collapse study: what each branch of a collapsing run changed, and what followed",
        """\
The collapse study (docs/results/snake/collapse.md) from finished branches of
collapsing runs (python train.py branch=<run> branch_epoch=N ...; run
directories or folders holding them). Each branch is described by what its
config changed against its parent's (control: nothing; branch_seed: a placebo).

Writes into --out: collapse_branches.md and .csv (per parent, branch epoch and
variant, and for the parent as it ran: the training successes in the epochs
after the branch epoch, the lowest moving success there, whether it collapsed
there and at which episode, and the final moving success).""",
        "python -m ber_torchrl.report collapse docs/results/snake/collapse/runs "
        "--out docs/results/snake/collapse",
    ),
    "robotics": (
        "the robotics study: our learners and SB3's HER on gymnasium goal tasks",
        """\
The robotics study (docs/results/robotics/, sweeps/robotics.sh) from finished
runs on gymnasium goal tasks: this project's (run directories or folders
holding them) and Stable-Baselines3's DDPG + HER (benchmarks/sb3_goal_her.py),
grouped by task and learner.

Writes into --out: robotics_table.md and .csv (per task and learner: the env
steps and episodes to 90 % moving success over the last 50 episodes, with
their interquartile mean and bootstrap interval over seeds, the final success,
the test success and the wall time), robotics_runs.csv (the same run by run),
robotics_<task>.png (the moving success against env steps, backward trials
included, mean over seeds and its 95 % band), robotics_improvement.md and .csv
(each arm's probability of improvement over its base, with its stratified
bootstrap interval) and robotics_profiles.png (performance profiles of the
test success).""",
        "python -m ber_torchrl.report robotics docs/results/robotics/runs "
        "--out docs/results/robotics",
    ),
    "preregistered": (
        "the pre-registered study: its endpoints and its six paired tests (PLAN.md)",
        """\
The pre-registered study (docs/results/preregistered/PLAN.md,
sweeps/preregistered.sh) from its finished runs, ours and SB3's, each run's arm
the name of its directory's parent (runs/<task>/<arm>/seed<N>).

Writes into --out: preregistered_tests.md and .csv (per hypothesis H1-H6: the
pairs by seed, each arm's IQM of the endpoint with its bootstrap interval, the
probability of improvement with its interval, Wilcoxon's exact signed-rank test,
Holm's adjusted p and the verdict by the plan's rule) and preregistered_arms.md
and .csv (per task and arm: env steps to 50 % and 90 %, the collapses, the
final test success and the hours the runs took).""",
        "python -m ber_torchrl.report preregistered docs/results/preregistered/runs "
        "--out docs/results/preregistered",
    ),
}
#: What each study reads (the positional arguments).
INPUTS = {"table1": "per_target.csv files, or folders holding one"}


def _parser() -> argparse.ArgumentParser:
    examples = "\n".join(f"  {example}" for *_, example in STUDIES.values())
    parser = argparse.ArgumentParser(
        prog="python -m ber_torchrl.report",
        description=DESCRIPTION,
        epilog=f"examples:\n{examples}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    out = {"type": Path, "help": "output directory (default report)"}
    parser.add_argument("--out", default=Path("report"), **out)  # also before the study
    studies = parser.add_subparsers(dest="study", required=True, metavar="study")
    for name, (summary, description, example) in STUDIES.items():
        study = studies.add_parser(
            name,
            help=summary.replace("%", "%%"),  # argparse formats help with %
            description=description,
            epilog=f"example:\n  {example}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        inputs = INPUTS.get(name, "run or sweep directories")
        study.add_argument("runs", nargs="+", type=Path, help=inputs)
        study.add_argument("--out", default=argparse.SUPPRESS, **out)  # else the one above
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)  # before torch loads, so --help answers at once
    from ber_torchrl.evaluation.runs import RunError
    from ber_torchrl.evaluation.study import rebuild_tables
    from ber_torchrl.report.bitflip import report_bitflip
    from ber_torchrl.report.collapse import report_collapse
    from ber_torchrl.report.preregistered import report_preregistered
    from ber_torchrl.report.robotics import report_robotics
    from ber_torchrl.report.snake import report_snake

    report = {
        "bitflip": report_bitflip,
        "snake": report_snake,
        "table1": rebuild_tables,
        "collapse": report_collapse,
        "robotics": report_robotics,
        "preregistered": report_preregistered,
    }
    report = report[args.study]
    try:
        written = report(args.runs, args.out)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
