"""The bit-flip study (paper Fig. 2): learning curves and the episodes-to-90 % table.

The paper's bit-flip epoch is one episode; with ``task.num_envs`` = 1, as the study runs, the
loop's epochs are episodes too, and the first episode whose last 50 reach 90 % is exact
(``episodes.first_episode_reaching``) even for runs recorded before per-episode successes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ber_torchrl.episodes import SUCCESS_LEVEL  # noqa: E402
from ber_torchrl.evaluation.runs import find_runs  # noqa: E402
from ber_torchrl.evaluation.seed_statistics import sample_sd  # noqa: E402
from ber_torchrl.evaluation.tables import write_csv, write_markdown  # noqa: E402
from ber_torchrl.report.runs import (  # noqa: E402
    episodes_to_reach,
    group_runs,
    run_window,
    seed_curve,
    success_curve,
)

COLORS = {"dqn": "tab:orange", "her": "tab:green", "ber": "tab:blue", "ber_her": "tab:purple"}


def _table_rows(groups) -> list[dict]:
    rows = []
    for (n_bits, algo), runs in groups.items():
        reached = [episodes_to_reach(run, SUCCESS_LEVEL) for run in runs]
        hit = [r for r in reached if r is not None]
        final = np.mean([success_curve(run)[-1] for run in runs])
        evaluated = np.mean([run.summary.get("eval_success", np.nan) for run in runs])
        rows.append(
            {
                "n_bits": n_bits,
                "algo": algo,
                "seeds": len(runs),
                "epochs": int(min(len(run.metrics["epoch"]) for run in runs)),
                "reached_90": f"{len(hit)}/{len(runs)}",
                "episodes_to_90_mean": f"{np.mean(hit):.0f}" if hit else "never",
                "episodes_to_90_sd": f"{sample_sd(hit):.0f}" if len(hit) > 1 else "",
                "final_success_mean50": f"{final:.3f}",
                "eval_success": f"{evaluated:.3f}",
                "wall_s_mean": f"{np.mean([run.summary['wall_s'] for run in runs]):.0f}",
            }
        )
    return rows


def _plot(groups, out: Path) -> Path:
    sizes = sorted({n for n, _ in groups})
    fig, axes = plt.subplots(2, len(sizes), figsize=(4 * len(sizes), 6), squeeze=False)
    for col, n_bits in enumerate(sizes):
        for (n, algo), runs in groups.items():
            if n != n_bits:
                continue
            for row, (column, label) in enumerate(
                (("return", "return"), ("success", "success rate"))
            ):
                mean, sd = seed_curve(runs, column, run_window(runs[0]))
                ax = axes[row, col]
                color = COLORS.get(algo)
                ax.plot(mean, label=f"{algo} ({len(runs)} seeds)", color=color)
                x = np.arange(len(mean))
                ax.fill_between(x, mean - sd, mean + sd, alpha=0.25, color=color)
                ax.set_ylabel(label)
                ax.set_xlabel("epoch")
        axes[0, col].set_title(f"n = {n_bits}")
        axes[1, col].legend(fontsize=8)
    fig.suptitle("Bit flip: 50-episode moving average, mean ± sample SD over seeds")
    fig.tight_layout()
    path = out / "bitflip_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report_bitflip(paths: list[Path], out: Path) -> list[Path]:
    """Curves (PNG) and a table (markdown, CSV) of bit-flip runs grouped by n and algo."""
    groups = group_runs(find_runs(paths, ("bitflip",)), ("task.n_bits", "algo.name"))
    out.mkdir(parents=True, exist_ok=True)
    rows = _table_rows(groups)
    legend = (
        "Per n and algorithm: the first episode whose moving success over the last 50 "
        "reaches 90 %, mean and sample SD (ddof = 1) over the seeds that reached it.\n\n"
    )
    return [
        _plot(groups, out),
        write_csv(out / "bitflip_table.csv", rows),
        write_markdown(out / "bitflip_table.md", rows, legend),
        write_csv(out / "bitflip_runs.csv", _run_rows(groups)),
    ]


def _run_rows(groups) -> list[dict]:
    """One row per run: the figures behind the table, seed by seed."""
    return [
        {
            "n_bits": n_bits,
            "algo": algo,
            "seed": run.config.seed,
            "episodes_to_90": episodes_to_reach(run, SUCCESS_LEVEL),
            "env_steps": run.summary["env_steps"],
            "eval_success": run.summary.get("eval_success"),
            "wall_s": round(run.summary["wall_s"]),
        }
        for (n_bits, algo), runs in groups.items()
        for run in sorted(runs, key=lambda run: run.config.seed)
    ]
