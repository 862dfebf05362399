"""DQN (Mnih et al. 2015) from TorchRL parts: QValueActor, EGreedyModule, DQNLoss, SoftUpdate."""

from __future__ import annotations

from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate

from ber_torchrl.config import AlgoConfig
from ber_torchrl.learners.base import Learner, adam, make_mlp


def make_dqn(env: EnvBase, algo: AlgoConfig, epochs: int) -> Learner:
    """Q-network on s ⊙ g, ε-greedy exploration annealed per epoch over at most the run's
    ``epochs``, double-DQN targets."""
    spec = env.full_action_spec_unbatched["action"]
    obs_dim = env.observation_spec[env.observation_key].shape[-1]
    q_net = make_mlp(obs_dim, spec.n, algo)
    actor = QValueActor(q_net, in_keys=[env.observation_key], spec=spec)
    policy = TensorDictSequential(env.goal_conditioner(), actor)
    exploration = EGreedyModule(
        spec,
        eps_init=algo.eps_start,
        eps_end=algo.eps_end,
        annealing_num_steps=max(1, min(algo.eps_decay_epochs, epochs)),
    )
    loss = DQNLoss(policy, action_space=spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=algo.gamma)
    return Learner(
        policy=policy,
        explore_policy=TensorDictSequential(policy, exploration),
        loss=loss,
        target_updater=SoftUpdate(loss, tau=algo.tau),
        optimizer=adam(loss.parameters(), lr=algo.lr),
        exploration=exploration,
    )
