"""Gymnasium goal envs (``observation`` / ``achieved_goal`` / ``desired_goal`` and a vectorised
``compute_reward``) as BER envs.

One gymnasium env per row of the batch, not one vector env: a backward trial sets each row's
simulator to a given state, which gymnasium's vector envs (TorchRL's ``GymEnv(num_envs=…)``
runs them in subprocesses) do not reach. The rows step in numpy and become one TensorDict per
step: a TorchRL ``GymWrapper`` per row (as before) cost more per step than FetchReach's
physics, in spec conversions of one row at a time. The state is the gymnasium observation
with the achieved goal after it, so that ``achieved_goal(state)`` is exact for any such env;
⊙ is the state with the desired goal after it. A twin is re-stepped (``protocols.Restep``) by
the same setter as a backward trial's start: Fetch's observation does not hold the arm's
joints, so its gripper is placed and the arm settles at rest there; K is measured in goal
space only.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ber_torchrl.envs.goal_gym_maps import (
    BACK_STEPS,
    MODEL_BACK_STEPS,
    SETTERS,
    WHOLE_OBSERVATION,
    named,
    reversal_for,
)
from ber_torchrl.envs.mujoco_joints import patch_joint_helpers
from ber_torchrl.envs.partial_steps import keep_unstepped, stepped_rows
from ber_torchrl.envs.protocols import ResetRestep
from ber_torchrl.envs.reversible import ReversibleEnv

GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


def _backward_generators(seed: int, rows: int) -> list[np.random.Generator]:
    """A generator per row for the resets of backward trials, apart from the forward ones'."""
    return [np.random.default_rng([seed, row, 1]) for row in range(rows)]


def _gym_envs(env: Any) -> list[Any]:
    """An unwrapped gymnasium env and those it holds (PointMaze's ball), whose generators a
    reset draws from."""
    held = [value for value in vars(env).values() if isinstance(value, gymnasium.Env)]
    return [env, *(inner.unwrapped for inner in held)]


def make_goal_env(env_id: str, register: str | None = None, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id)`` after importing ``register`` (the module that registers it);
    ``ValueError`` naming the key where the id is unknown or the env has no goal keys."""
    if register:
        gymnasium.register_envs(importlib.import_module(register))
    if env_id not in gymnasium.registry:
        close = difflib.get_close_matches(env_id, list(gymnasium.registry), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ValueError(f"task.env.env_id: {env_id!r} is not a registered gymnasium id{hint}")
    patch_joint_helpers()  # Fetch on MuJoCo >= 3.12
    env = gymnasium.make(env_id, **kwargs)
    space = env.observation_space
    keys = set(space.spaces) if isinstance(space, gymnasium.spaces.Dict) else set()
    if not set(GOAL_KEYS) <= keys:
        env.close()
        raise ValueError(
            f"task.env.env_id: {env_id} is not a goal env: its observations lack "
            f"{', '.join(sorted(set(GOAL_KEYS) - keys))} (it has a {type(space).__name__})"
        )
    return env


def _state_and_goal(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    return torch.cat([state, goal], -1)


class GoalGymEnv(ReversibleEnv, ResetRestep, EnvBase):
    """A batch of one gymnasium goal env (``env_id``) for BER; ``back_step`` is f, by name
    (``negate``, ``ball``) or dotted path, and ``set_state`` how a backward trial is placed.

    ``reverse`` is the time reversal of the gymnasium observation (:data:`REVERSALS` by name,
    or a dotted path to a function of the observation [..., o]; None: the id's own, Fetch's
    and PointMaze's velocities, else ``identity``). ``paired``: a backward trial's reset draws
    from a generator of its own (:meth:`_backward_reset`), so that the forward trials' starts
    and goals for a seed are the same for every learner; false: from the gymnasium env's own,
    as runs saved before the key did.
    """

    @classmethod
    def check_arguments(
        cls,
        env_id: str,
        register: str | None = None,
        back_step: str = "negate",
        set_state: str | None = None,
        gym_kwargs: dict[str, Any] | None = None,
        reverse: str | None = None,
        **others: Any,
    ) -> None:
        """Before any run directory: the id is registered and a goal env, f and the setter
        are found (``protocols.CHECK_ARGUMENTS``); ``ValueError`` naming the key."""
        if back_step not in MODEL_BACK_STEPS:
            named(back_step, BACK_STEPS, "task.env.back_step")
        reversal_for(env_id, reverse)
        if set_state:
            named(set_state, SETTERS, "task.env.set_state")
        try:
            make_goal_env(env_id, register, **(gym_kwargs or {})).close()
        except ImportError as error:
            raise ValueError(
                f"task.env.register: cannot import {register!r} ({error}); its extra: "
                'pip install -e ".[robotics]"'
            ) from None

    def __init__(
        self,
        env_id: str,
        batch_size: Sequence[int] = (1,),
        device: str = "cpu",
        register: str | None = None,
        back_step: str = "negate",
        set_state: str | None = None,
        max_steps: int | None = None,
        gym_kwargs: dict[str, Any] | None = None,
        reverse: str | None = None,
        paired: bool = False,
    ) -> None:
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if len(self.batch_size) != 1:
            raise ValueError(f"GoalGymEnv: batch_size must be one-dimensional, got {batch_size}")
        self._set_state = named(set_state, SETTERS, "task.env.set_state") if set_state else None
        self._reverse = reversal_for(env_id, reverse)
        self._paired = paired
        gyms = [make_goal_env(env_id, register, **(gym_kwargs or {})) for _ in range(*batch_size)]
        self._rows = gyms
        self._gym = gyms[0].unwrapped
        if back_step in MODEL_BACK_STEPS:
            self._f = MODEL_BACK_STEPS[back_step](self._gym)
        else:
            self._f = named(back_step, BACK_STEPS, "task.env.back_step")
        self._backward_rngs = _backward_generators(0, len(gyms))
        self.max_steps = int(max_steps or gyms[0].spec.max_episode_steps)
        self._seeds: list[int | None] = [None] * len(gyms)
        space = gyms[0].observation_space
        o, g = space["observation"].shape[-1], space["desired_goal"].shape[-1]
        self._sizes = (o, g)
        b = self.batch_size
        self.observation_spec = Composite(
            state=Unbounded((*b, o + g), device=device),
            desired_goal=Unbounded((*b, g), device=device),
            achieved_goal=Unbounded((*b, g), device=device),
            observation=Unbounded((*b, o + 2 * g), device=device),
            shape=b,
        )
        actions = gyms[0].action_space
        low, high = (torch.as_tensor(x, dtype=torch.float32) for x in (actions.low, actions.high))
        self.action_spec = Bounded(low.expand(*b, -1), high.expand(*b, -1), device=device)
        self.reward_spec = Unbounded((*b, 1), device=device)
        flag = Categorical(2, (*b, 1), dtype=torch.bool, device=device)
        self.full_done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=b
        )
        self._last: TensorDictBase | None = None

    # -- BER's contract ----------------------------------------------------------------

    def back_step_action(self, transition: TensorDictBase) -> torch.Tensor:
        return self._f(transition)

    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        return state[..., self._sizes[0] :]

    def time_reversed(self, state: torch.Tensor) -> torch.Tensor:
        """The observation part seen backwards (``task.env.reverse``), the achieved goal kept."""
        o = self._sizes[0]
        return torch.cat([self._reverse(state[..., :o]), state[..., o:]], -1)

    def goal_reached(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        # the env's own sparse reward, compared with the reward of the goal reached exactly,
        # both in one call of the env's vectorised compute_reward
        achieved_goal, goal = torch.broadcast_tensors(achieved_goal.double(), goal.double())
        rewards = self._reward(torch.stack([achieved_goal, goal]), torch.stack([goal, goal]))
        return rewards[0] >= rewards[1]

    def compute_reward(self, state, action, next_state, goal) -> torch.Tensor:
        return self._reward(self.achieved_goal(next_state), goal)

    def goal_conditioner(self) -> TensorDictModule:
        return TensorDictModule(_state_and_goal, ["state", "desired_goal"], ["observation"])

    def backward_start(self, forward_start: TensorDictBase) -> TensorDictBase:
        """From the forward goal back to the start: the start state with its achieved goal
        replaced by the forward goal (the setter moves the body there)."""
        state, goal = forward_start["state"], forward_start["desired_goal"]
        start = torch.cat([state[..., : self._sizes[0]], goal.to(state.dtype)], -1)
        return forward_start.empty().update(
            {"state": start, "desired_goal": self.achieved_goal(state)}
        )

    def restep(self, transitions: TensorDictBase) -> torch.Tensor:
        """Each root set by ``set_state`` (as a backward trial's start), then stepped."""
        if self._set_state is None:
            raise ValueError(
                f"task.env.set_state: none for {self._gym.spec.id}, so no twin can be re-stepped"
            )
        return super().restep(transitions)

    def restep_spaces(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """The observation where the setter sets all of it (:data:`WHOLE_OBSERVATION`)."""
        whole = self._set_state in WHOLE_OBSERVATION
        return {"observation": state[..., : self._sizes[0]]} if whole else {}

    def _reward(self, achieved: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        reward = self._gym.compute_reward(
            achieved.detach().cpu().double().numpy(), goal.detach().cpu().double().numpy(), {}
        )
        return torch.as_tensor(reward, dtype=torch.float32, device=achieved.device).reshape(
            *achieved.shape[:-1], 1
        )

    # -- TorchRL ------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator().manual_seed(int(seed or 0))
        self._seeds = [int(seed or 0) + i for i in range(len(self._rows))]
        self._backward_rngs = _backward_generators(int(seed or 0), len(self._rows))

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        given = tensordict is not None and "_reset" not in tensordict.keys()
        given = given and "state" in tensordict.keys()
        if given and self._set_state is None:
            raise RuntimeError(f"{self._gym.spec.id}: a backward trial needs task.env.set_state")
        mask = tensordict.get("_reset", None) if tensordict is not None else None
        rows = []
        for i, row in enumerate(self._rows):
            if self._last is not None and mask is not None and not bool(mask[i].any()):
                rows.append(self._last[i])
                continue
            seed, self._seeds[i] = self._seeds[i], None
            if given and self._paired and seed is None:
                out = self._backward_reset(row, i)
            else:
                out = row.reset(seed=seed)[0]
            if given:
                state = tensordict["state"][i].detach().cpu().double().numpy()
                env = row.unwrapped
                env.goal = tensordict["desired_goal"][i].detach().cpu().double().numpy().copy()
                if hasattr(env, "update_target_site_pos"):
                    env.update_target_site_pos()
                o = self._sizes[0]
                out = self._set_state(env, state[:o], state[o:])
            rows.append(self._observe(*(np.asarray(out[k]) for k in GOAL_KEYS)))
        self._last = torch.stack(rows).to(self.device)
        return self._last.clone()

    def _backward_reset(self, row: gymnasium.Env, i: int) -> dict[str, np.ndarray]:
        """A reset of row ``i`` that draws from the row's backward generator, not from the
        gymnasium env's own, so that the forward starts and goals are a learner's whatever
        its backward trials (``paired``)."""
        envs = _gym_envs(row.unwrapped)
        own = [env.np_random for env in envs]
        for env in envs:
            env.np_random = self._backward_rngs[i]
        try:
            return row.reset()[0]
        finally:
            for env, generator in zip(envs, own, strict=True):
                env.np_random = generator

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        stepped = stepped_rows(self, tensordict)
        actions = tensordict["action"].detach().cpu().numpy()
        steps = {}
        for i, row in enumerate(self._rows):
            if stepped is None or stepped[i]:  # TorchRL's partial step: the others not simulated
                steps[i] = row.step(actions[i])
        # a stepped row (EnvBase.step steps one at least) holds the others' places until
        # keep_unstepped gives them back as they came
        held = next(iter(steps.values()))
        rows = [steps.get(i, held) for i in range(len(self._rows))]
        observations = [row[0] for row in rows]
        result = self._observe(*(np.stack([o[k] for o in observations]) for k in GOAL_KEYS))
        reward, terminated, truncated = (
            torch.as_tensor(np.array([[row[k]] for row in rows])) for k in (1, 2, 3)
        )
        result["reward"] = reward.float()
        # an episode ends where it first reaches its goal, as every env's here (and the
        # twins' cut): gymnasium's goal envs only truncate
        reached = self.goal_reached(result["achieved_goal"], result["desired_goal"])
        result["terminated"] = terminated | reached
        result["truncated"] = truncated
        result["done"] = result["terminated"] | result["truncated"]
        result = keep_unstepped(tensordict, result.to(self.device), stepped)
        self._last = result.exclude("reward", "done", "terminated", "truncated")
        return result

    def _observe(
        self, observation: np.ndarray, achieved: np.ndarray, goal: np.ndarray
    ) -> TensorDict:
        """The env's tensordict from gymnasium's three entries, of one row or of the batch."""
        observation, achieved, goal = (
            torch.as_tensor(x).float() for x in (observation, achieved, goal)
        )
        state = torch.cat([observation, achieved], -1)
        return TensorDict(
            state=state,
            desired_goal=goal,
            achieved_goal=achieved,
            observation=_state_and_goal(state, goal),
            batch_size=state.shape[:-1],
        )
