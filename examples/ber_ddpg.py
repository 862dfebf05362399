"""How BER works, in one file: Algorithm 1 of the paper with DDPG on the soft snake robot.

Read top to bottom, in CleanRL's order: the env, the networks and TorchRL's DDPG loss, the
two replays R_f and R_b (R_b's writes back-stepped by ``BackStep``), then the loop: a forward
trial, a backward trial from the goal to the start with probability P_b, and N updates on
minibatches whose transitions come from R_b with probability P_{t,b} (the strategy S_t).
Everything is the library's public parts and TorchRL's; ``python train.py algo=ber
task=fixed_target`` runs the same algorithm with checkpoints, logging and the paper's budget.

    python examples/ber_ddpg.py --epochs 300          # prints its success curve
"""

from __future__ import annotations

import argparse
import logging

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate

from ber_torchrl import BERReplay, SoftSnakeEnv, make_backward_replay, make_schedule
from ber_torchrl.trials import run_trial, trial_stats


def main(epochs: int, envs: int, max_steps: int, updates: int, seed: int) -> list[float]:
    """Train for ``epochs`` epochs of ``envs`` episodes each; the success of each epoch."""
    torch.manual_seed(seed)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    # -- the env: an approximately reversible system with a goal (paper Sec. III) --------
    env = SoftSnakeEnv(
        batch_size=(envs,), task="fixed_target", target=(0.0, 0.3), max_steps=max_steps,
        total_epochs=epochs, seed=seed,
    )  # fmt: skip
    spec = env.full_action_spec_unbatched["action"]
    obs_dim = env.observation_spec[env.observation_key].shape[-1]
    act_dim = spec.shape[-1]

    # -- the networks behind the goal conditioner ⊙, and TorchRL's DDPG loss ------------
    # ⊙ rebuilds the policy input s ⊙ g from the raw state and the (back-stepped) goal
    actor = TensorDictSequential(
        env.goal_conditioner(),
        TensorDictModule(
            MLP(in_features=obs_dim, out_features=act_dim, num_cells=[256, 256]),
            in_keys=[env.observation_key],
            out_keys=["raw_action"],
        ),
        TanhModule(["raw_action"], ["action"], spec=spec),
    )
    critic = TensorDictSequential(
        env.goal_conditioner(),
        ValueOperator(
            MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=[256, 256]),
            in_keys=[env.observation_key, "action"],
        ),
    )
    explore = TensorDictSequential(
        actor, AdditiveGaussianModule(spec, sigma_init=0.2, sigma_end=0.2)
    )
    loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
    loss.make_value_estimator(gamma=0.98)
    target_update = SoftUpdate(loss, tau=0.05)
    optimiser = torch.optim.Adam(loss.parameters(), lr=1e-3)

    # -- R_f, R_b and S_t (Sec. II-B) ---------------------------------------------------
    replay = BERReplay(
        TensorDictReplayBuffer(storage=LazyTensorStorage(100_000)),  # R_f: real transitions
        make_backward_replay(env, 100_000),  # R_b: (s_{t+1}, ã_t, s_t), goal s_0, c → −c
        make_schedule("exponential", p0=0.5, rate=0.002, horizon=2500),  # P_{t,b} (and P_b)
        batch_size=256,
        episodes_per_epoch=envs,
        generator=torch.Generator().manual_seed(seed),
    )

    # -- Algorithm 1 ---------------------------------------------------------------------
    curve = []
    for epoch in range(1, epochs + 1):
        replay.set_epoch(epoch)  # P_{t,b} of this epoch's minibatches, P_b of its episodes
        env.set_epoch(epoch)
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            forward = run_trial(env, explore)  # lines 4-10: from a fresh start to the goal
            replay.extend(forward)  # lines 11-16: real ones into R_f, twins into R_b
            rows = replay.backward_trial_rows()  # line 18: which episodes P_b picks
            if rows.any():  # lines 19-20: a backward trial, from the goal to the start
                backward = run_trial(env, explore, env.backward_start(forward[..., 0]), rows)
                replay.extend(backward)
        for _ in range(updates):  # lines 22-25: minibatches drawn by S_t
            batch = replay.sample()
            losses = loss(batch)
            optimiser.zero_grad()
            (losses["loss_actor"] + losses["loss_value"]).backward()
            optimiser.step()
            target_update.step()
        success = trial_stats(forward)["success"].mean().item()
        curve.append(success)
        if epoch % 10 == 0 or epoch == epochs:
            recent = sum(curve[-10:]) / len(curve[-10:])
            p_backward = float(replay.p_backward)
            print(f"epoch {epoch}: success {recent:.2f} (last 10 epochs), P_tb {p_backward:.3f}")
    return curve


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="BER with DDPG on the soft snake robot.")
    parser.add_argument("--epochs", type=int, default=300)
    parser.add_argument("--envs", type=int, default=8, help="episodes side by side per epoch")
    parser.add_argument("--max-steps", type=int, default=60, help="periods per episode")
    parser.add_argument("--updates", type=int, default=50, help="updates per epoch (N)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(args.epochs, args.envs, args.max_steps, args.updates, args.seed)
