"""PPO (Schulman et al. 2017), the paper's on-policy baseline: ClipPPOLoss with GAE.

The actor is a tanh-Gaussian on s ⊙ g and the critic a state value V(s ⊙ g), both behind the
env's goal conditioner. Advantages are computed by the learner's ``advantage`` module when a
trial enters the on-policy batch (``ber_torchrl.replay.on_policy``).
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.modules import ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ber_torchrl.learners.actor_critic import tanh_gaussian_actor
from ber_torchrl.learners.base import Learner, adam, make_mlp, obs_action_dims


def make_ppo(
    env: EnvBase,
    *,
    hidden_sizes: Sequence[int],
    lr: float,
    gamma: float,
    clip_epsilon: float,
    entropy_coef: float,
    gae_lambda: float,
) -> Learner:
    """Clipped PPO at ``clip_epsilon`` with an entropy bonus of weight ``entropy_coef``, and
    GAE(γ = ``gamma``, λ = ``gae_lambda``) advantages, normalised per minibatch."""
    obs_dim, _ = obs_action_dims(env)
    # return_log_prob: the behaviour policy's log-prob, for the PPO ratio
    actor = tanh_gaussian_actor(env, hidden_sizes, return_log_prob=True)
    critic = TensorDictSequential(
        env.goal_conditioner(),
        ValueOperator(
            make_mlp(obs_dim, 1, hidden_sizes, env.device), in_keys=[env.observation_key]
        ),
    )
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=clip_epsilon,
        entropy_coeff=entropy_coef,
        normalize_advantage=True,
    )
    optimizer = adam(loss.parameters(), lr=lr)
    advantage = GAE(gamma=gamma, lmbda=gae_lambda, value_network=critic, device=env.device)
    return Learner(actor, actor, loss, None, optimizer, advantage=advantage)
