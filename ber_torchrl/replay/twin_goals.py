"""How many of R_b's twins share one goal: the share on the most common goal, the metrics'
``twins_top_goal``. Under the paper's rule a twin's goal is its segment's start, so on an env
that starts every episode at one point (FetchReach) R_b teaches that one goal.

Goals are counted on a grid of :data:`RESOLUTION` (two goals in one cell are one goal:
FetchReach's starts differ by 2.4e-7 m), over the twins written to R_b: its content until
its storage wraps, every twin it was given after.
"""

from __future__ import annotations

from collections import Counter

import torch

RESOLUTION = 1e-4  # the grid on which two goals count as one (the goal space's units)


class GoalCounts:
    """The twins counted per goal (its cell of the grid of side ``resolution``)."""

    def __init__(self, resolution: float = RESOLUTION) -> None:
        self.resolution = resolution
        self.counts: Counter[tuple[int, ...]] = Counter()
        self.total = 0

    def add(self, goals: torch.Tensor) -> None:
        """Count the goals [N, G] of N more twins."""
        if not goals.shape[0]:
            return
        cells = torch.round(goals.reshape(goals.shape[0], -1).double().cpu() / self.resolution)
        unique, counts = torch.unique(cells.long(), dim=0, return_counts=True)
        self.counts.update(dict(zip(map(tuple, unique.tolist()), counts.tolist(), strict=True)))
        self.total += goals.shape[0]

    def top_share(self) -> float:
        """The share of the counted twins on the most common goal; NaN before any twin."""
        if not self.total:
            return float("nan")
        return max(self.counts.values()) / self.total
