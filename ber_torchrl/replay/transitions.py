"""A trial as the replays read it: the mask of its real steps, and those steps alone.

Here, not beside ``trials.run_trial`` that sets the mask, so that the replays (a floor below
the loop) take a trial's transitions without importing the loop.
"""

from __future__ import annotations

from tensordict import TensorDictBase

MASK_KEY = ("collector", "mask")  # TorchRL's key for valid steps of a padded trajectory


def valid_transitions(trajectory: TensorDictBase) -> TensorDictBase:
    """The real transitions of a trial, flattened to ``[N]`` (what R_f stores)."""
    return trajectory[trajectory[MASK_KEY]].exclude("collector")
