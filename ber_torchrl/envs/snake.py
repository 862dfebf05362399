"""The soft snake robot's locomotion and navigation task (paper Sec. III-B) as a TorchRL env.

Over ~300 lines because the env is one unit: its specs, BER's contract (f, ⊙, the backward
start), the reward (Eqs. 12-14), the curriculum and the figures of merit read one state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch.linalg import vector_norm
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ber_torchrl.envs import snake_numpy, snake_state
from ber_torchrl.envs.partial_steps import keep_unstepped, on_rows, stepped_rows
from ber_torchrl.envs.physics.body import body_polyline
from ber_torchrl.envs.physics.checks import require_positive
from ber_torchrl.envs.physics.fused import PERIODS, check_step_size
from ber_torchrl.envs.physics.params import PneumaticParams
from ber_torchrl.envs.physics.pneumatic import PeriodCurvature
from ber_torchrl.envs.protocols import ResetRestep
from ber_torchrl.envs.reversible import ReversibleEnv
from ber_torchrl.envs.snake_state import STATE_DIM, com, heading, make_state, motion, start_com
from ber_torchrl.envs.snake_task import BACK_STEPS, RING_RADII, TASK_DEFAULTS, TASKS
from ber_torchrl.episodes import paper_episode


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap to (−π, π]."""
    return math.pi - torch.remainder(math.pi - angle, 2 * math.pi)


def relative_target(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """(ΔX, ΔY, Δθ) of Eq. 12: target minus COM, and θ_g − θ̄ ∈ (−π, π], θ_g = atan2(ΔY, ΔX)."""
    return heading_to(goal - com(state), state)


def heading_to(delta: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
    """:func:`relative_target` from its (ΔX, ΔY) = ``delta``, which the step's ΔL reads too."""
    theta_g = torch.atan2(delta[..., 1], delta[..., 0])
    return torch.cat([delta, wrap_angle(theta_g - heading(state)).unsqueeze(-1)], dim=-1)


def snake_policy_input(
    state: torch.Tensor, action_history: torch.Tensor, goal: torch.Tensor
) -> torch.Tensor:
    """s ⊙ g of Eq. 12: (ΔX, ΔY, Δθ) followed by the two-step bias history."""
    return torch.cat([relative_target(state, goal), action_history], dim=-1)


def deflection(delta_theta: torch.Tensor) -> torch.Tensor:
    """Δθ_r ∈ [0, π/2] of Eq. 14: approaching head-first or tail-first counts the same."""
    magnitude = delta_theta.abs()
    return torch.where(magnitude <= math.pi / 2, magnitude, math.pi - magnitude)


def wave_direction(action: torch.Tensor) -> torch.Tensor:
    """c ∈ {−1, 1} from the action's third entry: its sign, with 0 → +1."""
    return torch.where(action[..., 2] >= 0, 1.0, -1.0).to(action.dtype)


def _check_goal(name: str, goal: torch.Tensor, batch_size: tuple[int, ...]) -> None:
    """A target is a finite (x, y) in metres, per env of the batch."""
    expected = (*batch_size, 2)
    if tuple(goal.shape) != expected:
        raise ValueError(f"{name!r} must have shape {expected}, got {tuple(goal.shape)}")
    if not torch.isfinite(goal).all():
        raise ValueError(f"{name!r} must be finite, got {goal.flatten()[:4].tolist()}")


class SoftSnakeEnv(ReversibleEnv, ResetRestep, EnvBase):
    """Pneumatic soft snake robot reaching a target on the plane; one step = one period T.

    Keys: ``state`` [*B, 8] = (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄', x̄_0, ȳ_0) — the COM pose and velocity
    (the Markov state of the physics; θ̄ is not wrapped) and the episode's start COM, which
    fixes ΔL_0 of Eq. 13; ``desired_goal`` and ``achieved_goal`` [*B, 2] (target, COM);
    ``action_history`` [*B, 4] = (b_{a,1}, b_{a,2}) of the last two actions normalised by
    b_m, most recent first (its first entry is also b_pre of Eq. 9); ``observation`` [*B, 7]
    = s ⊙ g (:func:`snake_policy_input`); ``step_count``.

    Action [*B, 3] ∈ [−1, 1]: b_{a,1} = b_m a_0, b_{a,2} = b_m a_1 (Eq. 10-11) and
    c = sign(a_2) with 0 → +1. Out-of-range entries are clipped to [−1, 1]; NaN/inf or a
    wrong shape raise ``ValueError``.

    Reward Eq. 13-14 (defaults w_1 = −0.15, w_2 = −1, R_g = 50, ε = 0.03 m), evaluated after the
    step, ΔL_0 = |g − start| from the state's start entries (floored at ε) so that
    :meth:`compute_reward` needs nothing but (s, a, s', g); ``terminated`` when ΔL ≤ ε,
    ``truncated`` after ``max_steps`` periods.

    Tasks: ``fixed_target`` at ``target`` (default (0, 0.5) m); ``random_target`` on the
    half ring, area-uniform over the sectors α ∈ [0, ψ] ∪ (π/2 − ψ, π/2 + ψ] ∪ (π − ψ, π]
    with ψ = π i²/(4n²) for the run's episode i of n (:meth:`set_epoch`), or over the whole
    half ring when ``evaluation``.

    ``physics``: ``"fused"`` (the numba kernel of :mod:`physics.fused`, its step size ``dt``
    checked for stability once, when the env is built) or ``"reference"`` (the torch
    simulator, checked at every period); ``dt`` is the RK4 step of the simulator. ``params``:
    the robot, or its fields as plain values (``PneumaticParams.from_values``).

    Reset: COM at the origin, θ̄ = 0, at rest, in the static shape of zero-bias pressures at
    t_r = 0, zero history. In a plain reset (no ``"_reset"`` mask) the input's ``state`` (a
    position [*B, 2], pose [*B, 3], pose and velocity [*B, 6] or full state; missing entries
    are 0, the start is set to its COM), ``desired_goal`` and ``action_history`` replace
    these (BER's backward trials); a partial reset after a done starts afresh.
    """

    def __init__(
        self,
        batch_size: int | tuple[int, ...] = (),
        task: str = TASK_DEFAULTS.name,
        target: tuple[float, float] = TASK_DEFAULTS.target,
        params: PneumaticParams | Mapping[str, Any] | None = None,
        dt: float = TASK_DEFAULTS.dt,
        max_steps: int = TASK_DEFAULTS.max_steps,
        w_1: float = TASK_DEFAULTS.w_1,
        w_2: float = TASK_DEFAULTS.w_2,
        success_reward: float = TASK_DEFAULTS.success_reward,
        success_radius: float = TASK_DEFAULTS.success_radius,
        total_epochs: int = 10_000,
        evaluation: bool = False,
        seed: int | None = None,
        dtype: torch.dtype = torch.float32,
        physics: str = TASK_DEFAULTS.physics,
        device: str | torch.device = "cpu",
        back_step: str = TASK_DEFAULTS.back_step,
    ) -> None:
        for name, value, allowed in (("task", task, TASKS), ("back_step", back_step, BACK_STEPS)):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
        if physics not in PERIODS:
            raise ValueError(f"physics must be one of {tuple(PERIODS)}, got {physics!r}")
        _check_goal("target", torch.as_tensor(target, dtype=torch.float64), ())
        for name, value in (("max_steps", max_steps), ("total_epochs", total_epochs)):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        require_positive(dt=dt, success_radius=success_radius)
        batch_size = torch.Size([batch_size] if isinstance(batch_size, int) else batch_size)
        super().__init__(device=device, batch_size=batch_size)
        self.task, self.target, self.back_step = task, tuple(target), back_step
        if isinstance(params, Mapping):
            params = PneumaticParams.from_values(params)
        self.params = params or PneumaticParams()
        self.dt, self.max_steps, self.w_1, self.w_2 = dt, max_steps, w_1, w_2
        self.success_reward, self.success_radius = success_reward, success_radius
        self.total_epochs, self.evaluation, self.epoch = total_epochs, evaluation, 0
        self.dtype, self.physics, self.history_length = dtype, physics, 2
        self.numpy_dtype = torch.empty(0, dtype=dtype, device="cpu").numpy().dtype  # for _step
        if physics == "fused":
            check_step_size(dt, self.params)
        self._make_specs()
        self.set_seed(0 if seed is None else seed)

    def _make_specs(self) -> None:
        b, kw = self.batch_size, {"device": self.device, "dtype": self.dtype}
        self.observation_spec = Composite(
            state=Unbounded(shape=(*b, STATE_DIM), **kw),
            desired_goal=Unbounded(shape=(*b, 2), **kw),
            achieved_goal=Unbounded(shape=(*b, 2), **kw),
            action_history=Bounded(-1.0, 1.0, shape=(*b, 2 * self.history_length), **kw),
            observation=Unbounded(shape=(*b, 3 + 2 * self.history_length), **kw),
            step_count=Bounded(
                0, self.max_steps, shape=(*b, 1), dtype=torch.int64, device=self.device
            ),
            shape=b,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(*b, 3), **kw)
        self.reward_spec = Unbounded(shape=(*b, 1), **kw)
        flag = {"shape": (*b, 1), "dtype": torch.bool, "device": self.device}
        self.done_spec = Composite(
            done=Categorical(2, **flag),
            terminated=Categorical(2, **flag),
            truncated=Categorical(2, **flag),
            shape=b,
        )

    # -- the reversible-env contract -----------------------------------------

    def back_step_action(self, transition: TensorDictBase) -> torch.Tensor:
        """f of ``back_step``: the paper's (b_{a,1}, b_{a,2}, −c), the same biases with the wave
        reversed, or ``exact``'s ã = (b_{t−1}, −c), b_{t−1} from s_t's history.

        A period ramps the bias from b_{t−1} to b_t (Eq. 9), so its exact reverse ramps
        b_t → b_{t−1}; the twin's rebuilt history puts b_t (ã_{t+1}'s biases) before it.
        The wave entry is mirrored (a_2 → −a_2, and 0 → −1 since c(0) = +1) rather than set
        to ∓1, so that R_b's actions cover the actor's continuous range like R_f's do.
        """
        action = transition["action"]
        exact = self.back_step == "exact"
        biases = transition[self.history_key][..., :2] if exact else action[..., :2]
        mirrored = torch.where(action[..., 2] == 0, -1.0, -action[..., 2]).to(action.dtype)
        return torch.cat([biases.to(action.dtype), mirrored.unsqueeze(-1)], dim=-1)

    def history_entry(self, action: torch.Tensor) -> torch.Tensor:
        """The normalised biases (b_{a,1}, b_{a,2}) / b_m, clipped like the step clips them."""
        return action[..., :2].clamp(-1.0, 1.0)

    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        return com(state)

    def restep_spaces(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """Beside the COM, the pose (x̄, ȳ, (L/2)·θ̄): a turn weighs as the arc of the ends."""
        turn = 0.5 * self.params.length * heading(state).unsqueeze(-1)
        return {"pose": torch.cat([com(state), turn], dim=-1)}

    def with_episode_start(self, state: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        """The start COM (x̄_0, ȳ_0) that fixes ΔL_0 of Eq. 13, set to ``start``'s COM."""
        return make_state(motion(state), com(start))

    time_reversed = staticmethod(snake_state.time_reversed)  # the COM's velocity negated

    def goal_reached(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return vector_norm(goal - achieved_goal, dim=-1, keepdim=True) <= self.success_radius

    def compute_reward(self, state, action, next_state, goal) -> torch.Tensor:
        """Eq. 13 at s_{t+1}; ΔL_0 = |g − start| floored at ε (a start inside ε is a success)."""
        return self._outcome(next_state, goal)[0]

    def _outcome(self, next_state: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The reward, ΔL ≤ ε and (ΔX, ΔY, Δθ) at s_{t+1}, which a step needs, from one g − COM."""
        delta = goal - com(next_state)
        distance = vector_norm(delta, dim=-1, keepdim=True)
        start_distance = vector_norm(goal - start_com(next_state), dim=-1, keepdim=True)
        start_distance = start_distance.clamp(min=self.success_radius)
        target = heading_to(delta, next_state)
        heading_error = 2 * deflection(target[..., 2:3]) / math.pi
        reward = self.w_1 * distance / start_distance + self.w_2 * heading_error
        reached = distance <= self.success_radius
        return reward + self.success_reward * reached.to(reward.dtype), reached, target

    def goal_conditioner(self) -> TensorDictModule:
        return TensorDictModule(
            snake_policy_input,
            in_keys=[self.state_key, self.history_key, self.goal_key],
            out_keys=[self.observation_key],
        )

    # -- tasks ---------------------------------------------------------------------

    def set_epoch(self, epoch: int) -> None:
        """Enter training epoch ``epoch`` of ``total_epochs`` (from 1) of the curriculum
        (Sec. III-C-3). The paper's epoch is one episode, so row b of the batch B runs the
        run's episode i = (epoch − 1)·B + b + 1 of n = total_epochs·B."""
        if epoch < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        self.epoch = epoch

    @property
    def curriculum_angle(self) -> torch.Tensor:
        """ψ = π i² / (4 n²) per row ([*B]), at most π/4 (all the half ring), π/4 in evaluation."""
        kw = {"dtype": self.dtype, "device": self.device}
        if self.evaluation:
            return torch.full(self.batch_size, math.pi / 4, **kw)
        b = self.batch_size.numel()
        # The epoch's episodes; epoch 0 (before training) counts as episode 0.
        first = paper_episode(self.epoch - 1, b) + 1
        i = (first + torch.arange(b, dtype=torch.float64, device="cpu")).clamp(min=0)
        n = paper_episode(self.total_epochs, b)
        psi = (math.pi * i**2 / (4 * n**2)).clamp(max=math.pi / 4)
        return psi.reshape(self.batch_size).to(**kw)

    def _draw_goal(self, n: int) -> torch.Tensor:
        kw = {"dtype": self.dtype, "device": self.device}
        if self.task == "fixed_target":
            return torch.tensor(self.target, **kw).expand(n, 2).clone()
        draws = torch.rand(2, n, generator=self.rng, dtype=self.dtype, device="cpu")
        u_radius, u_angle = draws.to(self.device)
        r_min, r_max = RING_RADII
        radius = torch.sqrt(r_min**2 + u_radius * (r_max**2 - r_min**2))
        # Map u ∈ [0, 4ψ) onto the three sectors of widths ψ, 2ψ, ψ.
        psi = self.curriculum_angle.reshape(-1)
        u = 4 * psi * u_angle
        alpha = torch.where(
            u < psi, u, torch.where(u < 3 * psi, u + math.pi / 2 - 2 * psi, u + math.pi - 4 * psi)
        )
        return torch.stack([radius * torch.cos(alpha), radius * torch.sin(alpha)], dim=-1)

    # -- the paper's figures of merit ----------------------------------------------

    def episode_metrics(self, trajectory: TensorDictBase, mask: torch.Tensor) -> dict:
        """Per episode (Sec. III-C, Table I): average distance, mean ΔL_t / ΔL_0 over its
        steps; average deflection, mean Δθ_r (Eq. 14); average velocity, ΔL_0 / t_ep."""
        nxt = trajectory["next", self.state_key]
        goal = trajectory[self.goal_key]
        distance = vector_norm(goal - com(nxt), dim=-1)
        start_distance = vector_norm(goal - start_com(nxt), dim=-1)
        ratio = distance / start_distance.clamp(min=self.success_radius)
        bend = deflection(relative_target(nxt, goal)[..., 2])
        steps = mask.sum(-1).clamp(min=1)
        period = self.params.period
        return {
            "distance": (ratio * mask).sum(-1) / steps,
            "deflection": (bend * mask).sum(-1) / steps,
            "velocity": start_distance[..., 0] / (steps * period),
        }

    # -- Rerun view ----------------------------------------------------------------

    def body_polyline(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The body as N + 1 world-frame points, tail first ([*B, N + 1, 2]), for logging.

        At a period boundary the shape depends only on the last biases (Eq. 9 at t_r = T).
        """
        state = tensordict[self.state_key]
        last = tensordict[self.history_key][..., :2] * self.params.b_m
        flat_state, flat_last = state.reshape(-1, STATE_DIM), last.reshape(-1, 2)
        kw = {"dtype": state.dtype, "device": state.device}
        field = PeriodCurvature(
            flat_last, flat_last, torch.ones(flat_last.shape[0], **kw), self.params
        )
        s = self.params.body.arc_length(**kw)
        kappa = field(s, torch.zeros(1, 1, 1, **kw))[0]
        nodes = body_polyline(
            com(flat_state), heading(flat_state), kappa, self.params.body.segment_length
        )
        return nodes.reshape(*state.shape[:-1], *nodes.shape[-2:])

    # -- EnvBase ---------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator().manual_seed(int(seed) if seed is not None else 0)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        # A partial reset ("_reset" set, as after a done inside a rollout) starts afresh; only
        # a plain reset honours a given start, goal and history.
        given = tensordict if tensordict is not None else TensorDict(batch_size=self.batch_size)
        if "_reset" in given.keys():
            given = TensorDict(batch_size=self.batch_size)
        n, kw = self.batch_size.numel(), {"dtype": self.dtype, "device": self.device}
        start = given.get(self.state_key, None)
        # A pose [*B, 3], a pose and velocity [*B, 6] or a full state; missing entries 0.
        start = torch.zeros(*self.batch_size, 3, **kw) if start is None else start.to(**kw)
        state = make_state(motion(start))
        goal = given.get(self.goal_key, None)
        if goal is not None:
            _check_goal(self.goal_key, goal, self.batch_size)
        goal = self._draw_goal(n).reshape(*self.batch_size, 2) if goal is None else goal.to(**kw)
        history = given.get(self.history_key, None)
        shape = (*self.batch_size, 2 * self.history_length)
        history = torch.zeros(shape, **kw) if history is None else history.to(**kw)
        step_count = torch.zeros(*self.batch_size, 1, dtype=torch.int64, device=self.device)
        observation = snake_policy_input(state, history, goal)
        observed = self._observe(state, goal, history, step_count, observation)
        return TensorDict(observed, batch_size=self.batch_size, device=self.device)

    def _observe(self, state, goal, history, step_count, observation) -> dict[str, Any]:
        """The observation entries, tensors or arrays; ``observation`` is s ⊙ g."""
        keys = (self.state_key, self.goal_key, self.achieved_goal_key, self.history_key)
        entries = dict(zip(keys, (state, goal, com(state), history), strict=True))
        return {**entries, self.observation_key: observation, "step_count": step_count}

    def _checked_action(self, action: torch.Tensor) -> np.ndarray:
        """The action [N, 3] on the CPU in the env's dtype, clipped to [−1, 1]."""
        expected = (*self.batch_size, 3)
        if tuple(action.shape) != expected:
            raise ValueError(f"'action' must have shape {expected}, got {tuple(action.shape)}")
        action = action.numpy(force=True).reshape(-1, 3)
        if not np.isfinite(action).all():
            raise ValueError("'action' contains NaN or inf")
        return np.minimum(np.maximum(action.astype(self.numpy_dtype, copy=False), -1.0), 1.0)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        # numpy on the CPU, beside the kernel: at B = 1 torch's per-op cost was most of a step.
        action = self._checked_action(tensordict["action"])
        state, goal = (tensordict[k].numpy(force=True) for k in (self.state_key, self.goal_key))
        state, goal = state.reshape(-1, STATE_DIM), goal.reshape(-1, 2)
        history = tensordict[self.history_key].numpy(force=True).reshape(action.shape[0], -1)
        rows, b_m = stepped_rows(self, tensordict), action.dtype.type(self.params.b_m)
        c = (action[:, 2] >= 0).astype(action.dtype) * 2 - 1  # wave_direction: ±1, 0 → +1
        inputs = (action[:, :2] * b_m, history[:, :2] * b_m, c, motion(state))
        tensors = (torch.as_tensor(x, device=self.device) for x in inputs)
        moved = on_rows(rows, PERIODS[self.physics], *tensors, dt=self.dt, params=self.params)
        moved = moved.numpy(force=True)
        next_state = np.concatenate([moved, start_com(state).astype(moved.dtype)], axis=-1)
        next_history = np.concatenate([action[:, :2], history[:, :2]], axis=-1)
        step_count = tensordict["step_count"].numpy(force=True).reshape(-1, 1) + 1
        reward, terminated, target = self._cpu_outcome(next_state, goal)
        truncated = (step_count >= self.max_steps) & ~terminated
        observation = np.concatenate([target, next_history], axis=-1)  # snake_policy_input
        out = self._observe(next_state, goal, next_history, step_count, observation)
        out.update(reward=reward, terminated=terminated, truncated=truncated)
        out["done"] = terminated | truncated
        shaped = {k: torch.from_numpy(v.reshape(*self.batch_size, -1)) for k, v in out.items()}
        out = TensorDict(shaped, batch_size=self.batch_size, device=self.device)  # one build
        return keep_unstepped(tensordict, out, rows)

    def _cpu_outcome(self, next_state: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_outcome` of arrays [N, ...]: in numpy on the CPU, its bits; else on the env's
        device, where torch may round otherwise (the step's other operations are exact)."""
        weights = (self.w_1, self.w_2, self.success_reward, self.success_radius)
        if self.device.type == "cpu":
            return snake_numpy.outcome(next_state, goal, *weights)
        on_device = (torch.as_tensor(x, device=self.device) for x in (next_state, goal))
        return tuple(x.numpy(force=True) for x in self._outcome(*on_device))
