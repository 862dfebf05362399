"""The n-bit flipping game (paper Sec. II-C; Andrychowicz et al. 2017) as a TorchRL env."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ber_torchrl.envs.protocols import ResetRestep
from ber_torchrl.envs.reversible import ReversibleEnv


def bitflip_policy_input(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """s ⊙ g for the bit flip: the concatenation of bits and goal, as floats."""
    return torch.cat([state, goal], dim=-1).float()


class BitFlipEnv(ReversibleEnv, ResetRestep, EnvBase):
    """n bits, flip one per step, reach the goal bits.

    Keys: ``state`` (current bits), ``desired_goal``, ``achieved_goal`` (= ``state``),
    ``observation`` (s ⊙ g, see :func:`bitflip_policy_input`) and ``step_count``.
    Action: the index of the bit to flip, an integer in [0, n) (anything else raises
    ``ValueError``). Reward −[s_{t+1} ≠ g], so 0 on the step that
    reaches g; ``terminated`` when s = g, ``truncated`` after ``max_steps`` (default n).

    ``reset`` draws start and goal uniformly and independently; entries of the input
    tensordict under ``state`` / ``desired_goal`` are used instead when given (BER's
    backward trials reset to a chosen start and goal; a re-step, ``ResetRestep``, too: the
    bits and the goal are all a step reads).
    """

    def __init__(
        self,
        n_bits: int = 8,
        batch_size: int | tuple[int, ...] = (),
        max_steps: int | None = None,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if n_bits < 1:
            raise ValueError(f"n_bits must be >= 1, got {n_bits}")
        max_steps = n_bits if max_steps is None else max_steps
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        batch_size = torch.Size([batch_size] if isinstance(batch_size, int) else batch_size)
        super().__init__(device=device, batch_size=batch_size)
        self.n_bits = n_bits
        self.max_steps = max_steps
        self._make_specs()
        self.set_seed(0 if seed is None else seed)

    def _make_specs(self) -> None:
        b, n = self.batch_size, self.n_bits
        bits = Binary(n, shape=(*b, n), dtype=torch.int64, device=self.device)
        self.observation_spec = Composite(
            state=bits,
            desired_goal=bits.clone(),
            achieved_goal=bits.clone(),
            observation=Bounded(0.0, 1.0, shape=(*b, 2 * n), device=self.device),
            step_count=Bounded(
                0, self.max_steps, shape=(*b, 1), dtype=torch.int64, device=self.device
            ),
            shape=b,
        )
        self.action_spec = Categorical(n, shape=b, device=self.device)
        self.reward_spec = Unbounded(shape=(*b, 1), device=self.device)
        self.done_spec = Composite(
            done=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=self.device),
            terminated=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=self.device),
            truncated=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=self.device),
            shape=b,
        )

    # -- the reversible-env contract -----------------------------------------

    def back_step_action(self, transition: TensorDictBase) -> torch.Tensor:
        """f(a) = a: flipping the same bit again undoes the step exactly."""
        return transition["action"]

    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        return state

    def goal_reached(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return (achieved_goal == goal).all(dim=-1, keepdim=True)

    def compute_reward(self, state, action, next_state, goal) -> torch.Tensor:
        return self.goal_reached(next_state, goal).float() - 1.0

    def goal_conditioner(self) -> TensorDictModule:
        return TensorDictModule(
            bitflip_policy_input,
            in_keys=[self.state_key, self.goal_key],
            out_keys=[self.observation_key],
        )

    # -- EnvBase ---------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator().manual_seed(int(seed) if seed is not None else 0)

    def _random_bits(self) -> torch.Tensor:
        shape = (*self.batch_size, self.n_bits)
        return torch.randint(0, 2, shape, generator=self.rng, device="cpu").to(self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        # A partial reset ("_reset" set, as after a done inside a rollout) draws afresh; only a
        # plain reset honours a given start and goal.
        given = tensordict if tensordict is not None else TensorDict(batch_size=self.batch_size)
        if "_reset" in given.keys():
            given = TensorDict(batch_size=self.batch_size)
        state = given.get(self.state_key, None)
        goal = given.get(self.goal_key, None)
        state = self._random_bits() if state is None else state.to(torch.int64).clone()
        goal = self._random_bits() if goal is None else goal.to(torch.int64).clone()
        return self._observe(state, goal, torch.zeros_like(state[..., :1]))

    def _observe(
        self, state: torch.Tensor, goal: torch.Tensor, step_count: torch.Tensor
    ) -> TensorDict:
        return TensorDict(
            {
                self.state_key: state,
                self.goal_key: goal,
                self.achieved_goal_key: self.achieved_goal(state),
                self.observation_key: bitflip_policy_input(state, goal),
                "step_count": step_count,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _checked_action(self, action: torch.Tensor) -> torch.Tensor:
        if tuple(action.shape) != tuple(self.batch_size):
            raise ValueError(
                f"'action' must be bit indices of shape {tuple(self.batch_size)}, "
                f"got shape {tuple(action.shape)}"
            )
        bad = (action < 0) | (action >= self.n_bits)
        if action.is_floating_point():
            bad |= action != action.floor()  # NaN is bad too: it equals nothing
        if bad.any():
            raise ValueError(
                f"'action' must be integer bit indices in [0, {self.n_bits}), "
                f"got {action[bad].flatten()[:4].tolist()}"
            )
        return action.long()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict[self.state_key]
        goal = tensordict[self.goal_key]
        action = self._checked_action(tensordict["action"])
        flip = torch.nn.functional.one_hot(action, self.n_bits)
        next_state = state ^ flip
        step_count = tensordict["step_count"] + 1
        terminated = self.goal_reached(next_state, goal)
        truncated = (step_count >= self.max_steps) & ~terminated
        out = self._observe(next_state, goal, step_count)
        out.update(
            {
                "reward": self.compute_reward(state, action, next_state, goal),
                "terminated": terminated,
                "truncated": truncated,
                "done": terminated | truncated,
            }
        )
        return out
