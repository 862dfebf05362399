"""Twins held to Eq. 2: K per twin, and R_b's write-time filter that keeps those that hold.

Eq. 2 asks of f that the twin's action ã_t, taken at s_{t+1}, bring the env back near s_t:
‖s_{b,t} − s_t‖ ≤ K·‖s_{t+1} − s_t‖, s_{b,t} the real outcome, which an env that can take a
stored step again (``envs.protocols.Restep``) gives. :func:`twin_k` measures K per twin (the
reversibility diagnostic reads it too); :class:`TwinFilter` drops from R_b the twins whose K
exceeds a bound, as TR-DRL's dynamics-consistency filter does with its simulator.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.transforms import Transform

from ber_torchrl.envs.protocols import Restep
from ber_torchrl.envs.reversible import ReversibleEnv

#: The space every env has: the achieved goal, which the twins' goals and rewards read.
GOAL_SPACE = "goal"


def twin_k(
    env: ReversibleEnv, twins: TensorDictBase, reached: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """K of Eq. 2 per twin [N], by space (:data:`GOAL_SPACE` first, then the env's
    ``restep_spaces``): ‖s_{b,t} − s_t‖ / ‖s_{t+1} − s_t‖, where a twin's root holds s_{t+1}
    and its next state s_t, and s_{b,t} is ``reached`` (by default ``env.restep(twins)``);
    NaN where s_{t+1} = s_t."""
    if not isinstance(env, Restep):
        raise TypeError(f"{type(env).__name__} has no restep (envs.protocols.Restep)")
    key = env.state_key
    reached = env.restep(twins) if reached is None else reached
    states = {"from": twins[key], "to": twins["next", key], "reached": reached}
    views = {GOAL_SPACE: {name: env.achieved_goal(s) for name, s in states.items()}}
    for name, state in states.items():
        for space, view in env.restep_spaces(state).items():
            views.setdefault(space, {})[name] = view
    k = {}
    for space, view in views.items():
        to = view["to"].double()
        missed = torch.linalg.vector_norm(view["reached"].double() - to, dim=-1)
        moved = torch.linalg.vector_norm(view["from"].double() - to, dim=-1)
        k[space] = torch.where(moved > 0, missed / moved, torch.nan)
    return k


class TwinFilter(Transform):
    """Write-time transform of R_b after :class:`BackStep`: twins in, those that hold out.

    A twin is kept where its goal-space K (Eq. 2, :func:`twin_k`) is at most ``k_max``, or
    where it has no K (s_{t+1} = s_t: it claims no step to undo). ``env`` re-steps the twins
    and is left where the last re-step ended, so it must be an env of its own, never the one
    the trials run in. Sits before ``BackStep`` in a ``Compose``, whose inverse runs last to
    first. Counts the twins it sees and drops (:meth:`dropped_share`) until :meth:`recount`.
    """

    write_time_only = True  # a no-op at sample time (``replay.base.draw``)

    def __init__(self, env: EnvBase, k_max: float) -> None:
        if not isinstance(env, Restep):
            raise TypeError(f"{type(env).__name__} has no restep (envs.protocols.Restep)")
        if not k_max > 0:
            raise ValueError(f"k_max must be > 0, got {k_max}")
        super().__init__()
        # Kept out of the module tree: the env is a collaborator, not buffer state.
        self.__dict__["env"] = env
        self.k_max = k_max
        self.recount()

    def holds(self, twins: TensorDictBase) -> torch.Tensor:
        """Which twins of a flat [N] batch hold: bool [N], K of Eq. 2 ≤ ``k_max``, or no K."""
        k = twin_k(self.env, twins)[GOAL_SPACE]
        return ~(k > self.k_max)  # NaN > k_max is False: kept

    def _inv_call(self, twins: TensorDictBase | None) -> TensorDictBase | None:
        if twins is None:  # BackStep made none
            return None
        kept = twins[self.holds(twins)]
        self.seen += twins.shape[0]
        self.dropped += twins.shape[0] - kept.shape[0]
        return kept if kept.shape[0] else None  # (TensorDict.numel() of [0] is 1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Sample time: the twins were filtered at write time, nothing left to do."""
        return tensordict

    def recount(self) -> None:
        """Start the counts afresh (the replay does at each epoch)."""
        self.seen, self.dropped = 0, 0

    def dropped_share(self) -> float:
        """The share of the twins seen since :meth:`recount` that were dropped; NaN if none."""
        return self.dropped / self.seen if self.seen else float("nan")
