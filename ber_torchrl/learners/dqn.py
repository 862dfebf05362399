"""DQN (Mnih et al. 2015) from TorchRL parts: QValueActor, EGreedyModule, DQNLoss, SoftUpdate.

The update runs DQNLoss's maths on the batch's tensors (``learners.direct``), or with
``fast=False`` the loss module itself.
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss

from ber_torchrl.learners.base import Learner, adam, make_mlp, soft_update
from ber_torchrl.learners.direct import DirectDQN


def make_dqn(
    env: EnvBase,
    *,
    hidden_sizes: Sequence[int],
    lr: float,
    gamma: float,
    tau: float,
    eps_start: float,
    eps_end: float,
    eps_decay_epochs: int,
    epochs: int | None = None,
    fast: bool = True,
) -> Learner:
    """Q-network on s ⊙ g, ε-greedy exploration annealed linearly from ``eps_start`` to
    ``eps_end`` over ``eps_decay_epochs`` epochs (at most the run's ``epochs``), double-DQN
    targets, Polyak step ``tau``; ``fast=False``: TorchRL's public path (the loss's
    ``forward``, ``SoftUpdate``)."""
    if epochs is not None:
        eps_decay_epochs = max(1, min(eps_decay_epochs, epochs))
    spec = env.full_action_spec_unbatched["action"]
    obs_dim = env.observation_spec[env.observation_key].shape[-1]
    q_net = make_mlp(obs_dim, spec.n, hidden_sizes, env.device)
    actor = QValueActor(q_net, in_keys=[env.observation_key], spec=spec)
    policy = TensorDictSequential(env.goal_conditioner(), actor)
    exploration = EGreedyModule(
        spec,
        eps_init=eps_start,
        eps_end=eps_end,
        annealing_num_steps=eps_decay_epochs,
        device=env.device,
    )
    loss = DQNLoss(policy, action_space=spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=gamma)
    return Learner(
        policy=policy,
        explore_policy=TensorDictSequential(policy, exploration),
        loss=loss,
        target_updater=soft_update(loss, tau, fast),
        optimizer=adam(loss.parameters(), lr=lr),
        exploration=exploration,
        direct=DirectDQN(loss) if fast else None,
        # ε's ends are settings; ε itself anneals on from the parent's in a branch
        settings=("gamma", "eps_init", "eps_end"),
    )
