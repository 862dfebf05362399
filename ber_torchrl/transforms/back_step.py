"""Back-stepping (paper Sec. II-B, Algorithm 1 lines 14-15) as a replay-buffer write-time transform.

Each real transition (s_t, a_t, r_t, s_{t+1}) of a trajectory with start s_0 becomes its
back-stepped twin (s_{t+1} ⊙ s_0, ã_t, r_{b,t}, s_t ⊙ s_0) with ã_t = f(s_t, a_t, s_{t+1})
and r_{b,t} = r(s_{t+1}, ã_t, s_t, s_0): the reversed trajectory runs from the last state
back to s_0, which it reaches by construction (that is why s_0 is its goal). Like every
episode of the MDP, it ends where it first reaches its goal's neighbourhood; the twins
after that would start inside the goal and teach an R_g whatever the action.
``reference_back_step`` writes this for one episode as a loop over t; :class:`BackStep` does
it for a batch of rows at once (tests/test_back_step_reference.py: the two agree).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.envs.transforms import Transform

from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible


def reference_back_step(
    env: ReversibleEnv, episode: TensorDictBase, time_reversal: bool = False
) -> TensorDict:
    """The twins of one episode, Algorithm 1's lines 14-15 as a loop over t: what
    :class:`BackStep` computes for a batch at once, with the paper's goal (``twin_goal=start``)
    and cut (``cut_at_goal``). ``episode`` is ``[T]`` in TorchRL layout (s_t at the root, a_t,
    s_{t+1} under ``"next"``); the twins come in reversed time, keyed as BackStep writes them.
    """
    key, next_key = env.state_key, ("next", env.state_key)
    s = [*episode[key].unbind(0), episode[next_key][-1]]  # s_0 … s_T
    T, g = len(s) - 1, env.achieved_goal(s[0])  # g: the twins' goal is the start s_0
    seen = env.time_reversed if time_reversal else lambda state: state
    a_tilde = []  # ã_t = f(s_t, a_t, s_{t+1}), f reading the states as the twin sees them
    for t in range(T):
        transition = episode[t].clone().set(key, seen(s[t])).set(next_key, seen(s[t + 1]))
        a_tilde.append(env.back_step_action(transition))
    twins = []
    for t in reversed(range(T)):  # the reversed episode s_T → … → s_0, which starts at s_T
        s_t, s_t1 = (seen(env.with_episode_start(x, s[T])) for x in (s[t], s[t + 1]))
        reached = env.goal_reached(env.achieved_goal(s_t), g)
        twin = TensorDict({key: s_t1, "action": a_tilde[t], env.goal_key: g})
        twin["next"] = {key: s_t, "reward": env.compute_reward(s_t1, a_tilde[t], s_t, g)}
        twin["next", "terminated"] = reached
        if env.history_length:  # ⊙'s history, reversed: ã_{t+1}, ã_{t+2}, … at s_{t+1}
            L = env.history_length
            h = [env.history_entry(a_tilde[j]) for j in range(t, min(t + L + 1, T))]
            h += [torch.zeros_like(h[0])] * (L + 1 - len(h))  # none before s_T, its start
            twin[env.history_key] = torch.cat(h[1:], -1)
            twin["next", env.history_key] = torch.cat(h[:-1], -1)
        twins.append(twin)
        if reached:  # like every episode, the reversed one ends at its goal
            break
    return torch.stack(twins)


def _flag(td: TensorDictBase, key: NestedKey, default: bool) -> torch.Tensor:
    """A ``[N, T]`` bool view of a per-step flag such as ``("next", "done")``."""
    value = td.get(key, None)
    if value is None:
        return torch.full(td.shape, default, dtype=torch.bool, device=td.device)
    return value.reshape(*td.shape, -1).any(-1)


def _segments(
    done: torch.Tensor, valid: torch.Tensor, is_init: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """First and last index of the episode segment each step of a ``[N, T]`` grid lies in.

    A segment starts at t = 0, after a done or an invalid step, and where ``is_init``
    is set; it ends symmetrically. Segments never cross a done, an invalid step or a row.
    """
    n_rows, horizon = done.shape
    t = torch.arange(horizon, device=done.device).expand(n_rows, horizon)
    starts = is_init.clone()
    starts[:, 0] = True
    starts[:, 1:] |= done[:, :-1] | ~valid[:, :-1]
    ends = done | ~valid
    ends[:, -1] = True
    ends[:, :-1] |= starts[:, 1:] | ~valid[:, 1:]  # before a start or a padded step
    start = torch.where(starts, t, 0).cummax(-1).values
    last = torch.where(ends, t, horizon - 1).flip(-1).cummin(-1).values.flip(-1)
    return start, last


class BackStep(Transform):
    """Write-time transform of R_b: trajectories in, back-stepped transitions out.

    Input: a trajectory tensordict in TorchRL layout (``[T]``, ``[B, T]`` or more leading
    dims, time last) carrying the env's raw keys at the root and under ``"next"``.
    Output (:meth:`back_step`, or ``inv`` when R_b's ``extend`` calls it): a flat ``[M]``
    batch of back-stepped transitions with the same keys as the forward ones, where

    * every key present both at the root and under ``"next"`` is swapped (s_t ↔ s_{t+1}),
      and states that record their episode's start get the reversed one's
      (``env.with_episode_start``, the segment's last state);
    * the desired goal (root and next) is g_b = achieved_goal(s_0), s_0 the first state of
      the transition's episode segment (``future_share`` = 0, the paper's rule); with
      ``future_share`` > 0, that share of the twins (each drawn from ``generator``) takes
      instead a goal drawn uniformly from the achieved goals that come later along its
      reversed episode (those of s_t, s_{t−1}, … down to the reversed episode's end), as HER's
      ``future`` strategy does; achieved goals are recomputed;
    * with ``time_reversal``, both states of every twin are seen running backwards
      (``env.time_reversed``: velocities negated), and f reads them so: the transition it
      gets holds s_t and s_{t+1} reversed;
    * ``action`` = ã_t = f(s_t, a_t, s_{t+1}); ``("next", "reward")`` = r(s_{t+1}, ã_t, s_t, g_b);
    * ``("next", "terminated")`` = ``done`` = goal_reached(achieved_goal(s_t), g_b),
      ``truncated`` = False (root flags likewise for s_{t+1});
    * the action history (``history_length`` > 0) is rebuilt for reversed time: at s_{t+1}
      it holds ã_{t+1}, ã_{t+2}, …, at s_t it holds ã_t, ã_{t+1}, … (most recent first),
      zero past the end of the segment, where the reversed episode starts;
    * ``step_count`` and ``is_init``, when present, count reversed time;
    * the policy input is rebuilt by ``env.goal_conditioner()`` (⊙);
    * with ``cut_at_goal`` (the default), each reversed segment ends at its first twin
      whose next state reaches g_b (its start s_0); the later twins are dropped. The
      kept ones are the reversed episode's first steps, so their histories and step counts
      are those of the uncut segment. The cut reads g_b whatever goal a twin is given.

    Episode segments are cut at ``("next", "done")``, at invalid steps (``mask_key``, e.g. the
    collector's ``("collector", "mask")``; invalid steps are dropped) and where ``is_init``
    is set. A row that starts mid-episode takes its first state as s_0: the reversed
    segment still ends exactly there, so its twins stay a goal-reaching reversed trajectory
    (``is_init`` marks starts that no done precedes, it does not move s_0 out of the row). Each
    reversed segment is written contiguously in reversed time, so R_b holds whole reversed
    episodes (usable by episode-aware samplers), in the order of the forward segments.
    Keys present only at the root (collector ids, policy outputs) are copied from the forward
    step; losses recompute policy outputs.
    """

    write_time_only = True  # a no-op at sample time (``replay.base.draw``)

    def __init__(
        self,
        env: ReversibleEnv,
        *,
        cut_at_goal: bool = True,
        time_reversal: bool = False,
        future_share: float = 0.0,
        generator: torch.Generator | None = None,
        action_key: NestedKey = "action",
        reward_key: NestedKey = "reward",
        mask_key: NestedKey = ("collector", "mask"),
        is_init_key: NestedKey = "is_init",
        step_count_key: NestedKey = "step_count",
    ) -> None:
        super().__init__()
        # Kept out of the module tree: the env is a collaborator, not buffer state.
        self.__dict__["env"] = check_reversible(env)
        self.goal_conditioner = env.goal_conditioner()
        if not 0.0 <= future_share <= 1.0:
            raise ValueError(f"future_share must be in [0, 1], got {future_share}")
        self.cut_at_goal = cut_at_goal
        self.time_reversal = time_reversal
        self.future_share = future_share
        self.generator = torch.Generator() if generator is None else generator
        self.action_key = action_key
        self.reward_key = reward_key
        self.mask_key = mask_key
        self.is_init_key = is_init_key
        self.step_count_key = step_count_key

    # -- replay-buffer hooks ---------------------------------------------------

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase | None:
        if self.parent is not None:
            raise ValueError("BackStep is a replay-buffer transform, not an env transform.")
        out = self.back_step(tensordict)
        return out if out.shape[0] else None  # (TensorDict.numel() of [0] is 1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Sample time: the twins were built at write time, nothing left to do."""
        return tensordict

    # -- the transform ---------------------------------------------------------

    def back_step(self, trajectory: TensorDictBase) -> TensorDictBase:
        """The back-stepped transitions of ``trajectory``, flat ``[M]`` (see the class doc)."""
        env = self.env
        if not trajectory.ndim:
            raise ValueError("BackStep needs a trajectory with a time dimension, got batch []")
        td = trajectory.reshape(-1, trajectory.shape[-1])
        n_rows, horizon = td.shape
        valid = _flag(td, self.mask_key, True)
        start, last = _segments(
            _flag(td, ("next", "done"), False), valid, _flag(td, self.is_init_key, False)
        )
        t = torch.arange(horizon, device=td.device).expand(n_rows, horizon)
        row = torch.arange(n_rows, device=td.device).unsqueeze(-1) * horizon
        # Mirroring t inside its segment writes each segment in reversed time.
        mirror = torch.where(valid, start + last - t, t)
        src = (row + mirror)[valid]
        t_fwd, last_fwd = mirror[valid], last[valid]  # forward time and segment end per output
        flat = td.reshape(-1)
        out = flat[src]  # the forward transitions in output order (a copy), edited below

        state_key = env.state_key
        s_t, s_next = out[state_key], out["next", state_key]
        segment = (row + start)[valid]
        start_goal = env.achieved_goal(flat[state_key][segment])
        if self.time_reversal:  # f is written for the reversed states, so it reads them
            out[state_key] = env.time_reversed(s_t)
            out["next", state_key] = env.time_reversed(s_next)
        tilde_a = env.back_step_action(out)
        # The reversed episode starts where the forward segment ended.
        reversed_start = flat["next", state_key][(row + last)[valid]]
        s_t = env.with_episode_start(s_t, reversed_start)
        s_next = env.with_episode_start(s_next, reversed_start)
        if self.time_reversal:
            s_t, s_next = env.time_reversed(s_t), env.time_reversed(s_next)
        end = start[valid]  # each twin's reversed episode ends at forward time ``end``
        if self.cut_at_goal:  # at its first twin reaching g_b = s_0
            reached_start = env.goal_reached(env.achieved_goal(s_t), start_goal).reshape(-1)
            end = _episode_end(reached_start, segment, t_fwd, n_rows * horizon)
        goal = start_goal
        if self.future_share > 0:
            offsets = row.expand(n_rows, horizon)[valid]
            goal = self._future_goals(flat[state_key], start_goal, offsets, end, t_fwd)

        _swap_root_and_next(out)
        out[state_key], out["next", state_key] = s_next, s_t
        out[self.action_key] = tilde_a
        for key in (env.goal_key, ("next", env.goal_key)):
            out[key] = goal.to(out.get(key, goal).dtype)
        out[env.achieved_goal_key] = env.achieved_goal(s_next)
        out["next", env.achieved_goal_key] = env.achieved_goal(s_t)
        reward = env.compute_reward(s_next, tilde_a, s_t, goal)
        out["next", self.reward_key] = reward.to(out["next", self.reward_key].dtype)
        reached = env.goal_reached(env.achieved_goal(s_t), goal)
        _set_done(out, ("next",), reached)
        _set_done(out, (), env.goal_reached(env.achieved_goal(s_next), goal))
        self._set_reversed_time(out, (last_fwd - t_fwd).unsqueeze(-1))
        if env.history_length > 0:
            self._set_history(out, n_rows * horizon, tilde_a, src, t_fwd, last_fwd)
        self.goal_conditioner(out)
        self.goal_conditioner(out["next"])
        if self.cut_at_goal:
            out = out[t_fwd >= end]
        return out

    def _future_goals(
        self,
        states: torch.Tensor,
        start_goal: torch.Tensor,
        row: torch.Tensor,
        end: torch.Tensor,
        t: torch.Tensor,
    ) -> torch.Tensor:
        """HER's ``future`` goals on the reversed episodes: for ``future_share`` of the twins,
        the achieved goal of s_j, j uniform in [``end``, t] (the twin's next state s_t and those
        after it in reversed time, down to the reversed episode's last); g_b for the others.

        ``states`` is the flat forward grid's root states, ``row`` each twin's row offset in it.
        """
        n = t.shape[0]
        u = torch.rand(2, n, generator=self.generator, device="cpu").to(t.device)
        j = end + (u[1] * (t - end + 1)).long().clamp(max=t - end)
        future = self.env.achieved_goal(states[row + j])
        chosen = (u[0] < self.future_share).unsqueeze(-1)
        return torch.where(chosen, future.to(start_goal.dtype), start_goal)

    def _set_reversed_time(self, out: TensorDictBase, steps: torch.Tensor) -> None:
        """step_count and is_init of the reversed episode, which starts at the segment's end.

        ``steps`` is each output transition's index in its reversed episode.
        """
        keys = set(out.keys(True, True))
        for key, value in (
            (self.step_count_key, steps),
            (("next", self.step_count_key), steps + 1),
            (self.is_init_key, steps == 0),
            (("next", self.is_init_key), torch.zeros_like(steps, dtype=torch.bool)),
        ):
            key = unravel_key(key)
            if key in keys:
                out[key] = value.to(out[key].dtype).reshape(out[key].shape)

    def _set_history(
        self,
        out: TensorDictBase,
        grid_size: int,
        tilde_a: torch.Tensor,
        src: torch.Tensor,
        t: torch.Tensor,
        last: torch.Tensor,
    ) -> None:
        """Reversed-time action histories: ã_{t+j}, j = 0 … L, zero past the segment's end.

        ``src`` indexes the flat forward grid; ``t`` and ``last`` are each output
        transition's forward time and the end of its segment. The loop runs over the
        history length L, never over time.
        """
        env = self.env
        entries = env.history_entry(tilde_a)
        grid = entries.new_zeros((grid_size, *entries.shape[1:]))
        grid[src] = entries  # ã of each forward step, on the forward grid
        lagged = []
        for j in range(env.history_length + 1):
            inside = (t + j <= last).reshape(-1, *([1] * (entries.ndim - 1)))
            shifted = grid[(src + j).clamp(max=grid_size - 1)]
            lagged.append(torch.where(inside, shifted, torch.zeros_like(shifted)))
        key = env.history_key
        dtype = out.get(key).dtype
        out[key] = torch.cat(lagged[1:], -1).to(dtype)
        out["next", key] = torch.cat(lagged[:-1], -1).to(dtype)


def _episode_end(
    reached: torch.Tensor, segment: torch.Tensor, t: torch.Tensor, n_segments: int
) -> torch.Tensor:
    """The forward time of each twin's reversed episode's last twin: its first one that
    reaches the goal; a reversed episode keeps the twins of t ≥ that.

    ``segment`` names each twin's forward segment (an id < ``n_segments``), ``t`` is its
    forward time. The
    reversed episode runs down t, so its first goal-reaching twin is the one of largest t;
    one always exists, the twin of t = segment start arriving at s_0 itself.
    """
    first_reach = t.new_full((n_segments,), -1).scatter_reduce(
        0, segment, torch.where(reached, t, -1), "amax"
    )
    return first_reach[segment]


def _set_done(out: TensorDictBase, prefix: tuple, terminated: torch.Tensor) -> None:
    """done = terminated, truncated = False: a back-stepped episode ends only at its goal.

    Root flags are written only where the forward data carries them; under "next" the
    done and terminated flags are always written, as every off-policy loss reads them.
    """
    never = torch.zeros_like(terminated)
    for name, value in (("done", terminated), ("terminated", terminated), ("truncated", never)):
        key = (*prefix, name)
        current = out.get(key, None)
        if current is not None:
            out[key] = value.reshape(current.shape)
        elif prefix and name != "truncated":
            out[key] = value


def _swap_root_and_next(td: TensorDictBase) -> None:
    """Swap, in place, each entry present both at the root and under "next" (s_t ↔ s_{t+1})."""
    nxt = td.get("next")
    for key in set(td.exclude("next").keys(True, True)) & set(nxt.keys(True, True)):
        td[key], nxt[key] = nxt[key], td[key]
