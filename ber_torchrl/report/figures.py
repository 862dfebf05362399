"""What the studies' learning curves share: one colour and line style per learner, the same
in every figure; the mean over seeds with a band that stays inside the seeds' range (so
inside [0, 1] for a success rate); and the 90 % line.
"""

from __future__ import annotations

import numpy as np

from ber_torchrl.episodes import SUCCESS_LEVEL
from ber_torchrl.evaluation.seed_statistics import BOOT_SEED

#: Each learner's (colour, line style): no two share either, so that readers who cannot
#: tell the colours apart can tell the lines apart.
STYLES = {
    "ddpg": ("tab:orange", "-"),
    "her": ("tab:green", "--"),
    "ber": ("tab:blue", "-."),
    "ber_her": ("tab:purple", ":"),
    "sb3_her": ("tab:gray", (0, (5, 1))),
    "ber_her_handoff": ("tab:brown", (0, (3, 1, 1, 1, 1, 1))),
    "ppo": ("tab:red", (0, (1, 1))),
    "ber_td3": ("tab:pink", (0, (8, 2, 1, 2))),
    "ber_distil": ("tab:olive", (0, (5, 3))),
    "ber_handoff": ("tab:cyan", (0, (2, 3))),
}
#: The resamples of a curve's band.
BAND_RESAMPLES = 1000
BAND = (
    "shaded: the 95 % percentile bootstrap interval of the mean over seeds "
    f"({BAND_RESAMPLES:,} resamples of the seeds)"
)


def line_style(learner: str) -> dict:
    """``color`` and ``linestyle`` for ``ax.plot`` (matplotlib's own for an unknown learner)."""
    color, linestyle = STYLES.get(learner, (None, "-"))
    return {"color": color, "linestyle": linestyle}


def mean_band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``curves`` [seeds, points]: the mean over seeds and the 95 % percentile
    bootstrap interval of that mean (the seeds resampled with replacement, the same resamples
    for every column). A mean of resampled seeds lies between the seeds' least and most, so
    the band never leaves the range the values can take."""
    rng = np.random.default_rng(BOOT_SEED)
    resampled = curves[rng.integers(len(curves), size=(BAND_RESAMPLES, len(curves)))].mean(1)
    low, high = np.quantile(resampled, (0.025, 0.975), axis=0, method="inverted_cdf")
    return curves.mean(0), low, high


def draw_curve(ax, x: np.ndarray, curves: np.ndarray, learner: str, label: str) -> None:
    """The mean of ``curves`` over seeds against ``x`` in the learner's style, and its band."""
    mean, low, high = mean_band(curves)
    style = line_style(learner)
    (line,) = ax.plot(x, mean, label=label, **style)
    ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2, linewidth=0)


def draw_level(ax) -> None:
    """The 90 % success line."""
    ax.axhline(SUCCESS_LEVEL, color="black", linestyle=":", linewidth=0.8)
