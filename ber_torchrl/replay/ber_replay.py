"""BER's replay (paper Sec. II-B, Algorithm 1): R_f, R_b and the sampling strategy S_t.

R_f and R_b are ordinary TorchRL replay buffers (any storage, sampler or subclass, e.g.
``HERReplayBuffer`` as R_f for BER+HER); R_b's write-time transform is :class:`BackStep`,
so ``backward_replay.extend(trajectory)`` stores the back-stepped twins. Names, here as in
the config and the metrics: P_{t,b} is ``p_backward``, P_b is ``p_trial``. S_t draws each
transition of a minibatch from R_b with probability P_{t,b} (``p_backward``) and from R_f
otherwise, by asking each buffer's own ``sample`` for its share. This is composition rather
than a ``ReplayBufferEnsemble``: an ensemble picks whole member buffers per batch and reads
their storages directly, skipping the members' ``_sample`` and with it HER's relabelling.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs.transforms import Compose, Transform

from ber_torchrl.envs.reversible import ReversibleEnv
from ber_torchrl.episodes import EPISODE_WINDOW, paper_episode
from ber_torchrl.replay.base import Replay, draw, lazy_storage
from ber_torchrl.replay.persistence import buffer_state, load_buffer_state
from ber_torchrl.replay.schedules import Schedule
from ber_torchrl.replay.twin_goals import GoalCounts
from ber_torchrl.transforms.back_step import BackStep
from ber_torchrl.transforms.twin_filter import TwinFilter

COUNTS = ("episodes", "epochs")  # what i of P_{t,b} and P_b counts (see BERReplay)


def _transform_parts(replay: ReplayBuffer) -> list[Transform]:
    """A buffer's write-time transforms: BackStep, and the twin filter where there is one."""
    transform = replay.transform
    return transform.transforms if isinstance(transform, Compose) else [transform]


def make_backward_replay(
    env: ReversibleEnv,
    storage_size: int,
    *,
    cut_at_goal: bool = True,
    twin_filter: TwinFilter | None = None,
    time_reversal: bool = False,
    future_share: float = 0.0,
    twin_generator: torch.Generator | None = None,
    **kwargs: Any,
) -> TensorDictReplayBuffer:
    """R_b: a ``TensorDictReplayBuffer`` on the env's device whose write-time transform is
    ``BackStep(env)``, then ``twin_filter`` where given (the twins that hold, Eq. 2).

    ``cut_at_goal``, ``time_reversal``, ``future_share`` and ``twin_generator`` (BackStep's
    ``generator``: the future goals' draws) go to :class:`BackStep`; ``kwargs`` go to the
    buffer (``sampler``, ``generator``, ``batch_size``…).
    """
    transform = BackStep(
        env,
        cut_at_goal=cut_at_goal,
        time_reversal=time_reversal,
        future_share=future_share,
        generator=twin_generator,
    )
    if twin_filter is not None:
        transform = Compose(twin_filter, transform)  # an inverse runs last to first
    return TensorDictReplayBuffer(storage=lazy_storage(storage_size), transform=transform, **kwargs)


class BERReplay(Replay):
    """R_f, R_b and S_t: the replay of Algorithm 1.

    Args:
        forward_replay: R_f, any TorchRL replay buffer of transitions.
        backward_replay: R_b, a replay buffer with a :class:`BackStep` write-time transform
            (see :func:`make_backward_replay`), and a :class:`TwinFilter` after it if any,
            whose share of dropped twins each epoch is the ``twins_dropped`` figure.
        schedule: P_{t,b} as a function of the paper's epoch i (see ``schedules``).

    Keyword Args:
        trial_schedule: P_b, the probability that an episode is followed by a backward
            trial; defaults to ``schedule`` (P_b = P_{t,b}, Sec. III-C).
        episodes_per_epoch: B, the forward trials run side by side in one epoch of the loop.
        count: how i is counted. ``"episodes"``: the paper's epoch is one episode, so the
            loop's epoch e (from 1) holds episodes (e − 1)·B + 1 … e·B, each with its own
            P_b draw, and the minibatches after it use P_{t,b}(e·B). ``"epochs"``: i = e,
            and one P_b draw decides for the whole batch (the schedule of a run of B = 1
            stretched B-fold; kept for the ablation).
        generator: the source of randomness of S_t and of the backward-trial draws
            (the buffers keep their own samplers' generators).
        mask_key: validity mask of collected data; invalid (padded) steps are not stored.
        backward_key: where each sampled transition's origin is marked (True: from R_b).
        batch_size: default size of :meth:`sample`.
        keys: the entries a minibatch carries (``Learner.in_keys``); None: all.
        distil_at: P_{t,b} = 0 from the epoch after the moving success (a full window,
            given to :meth:`end_epoch`) first reaches this level; None: the schedule alone
            decides. The distillation of Sec. II-B at once rather than by decay: the
            collapse study (``docs/results/snake/collapse.md``) found R_b's draws behind
            the snake's collapses once it succeeds. P_b keeps its schedule, unless:
        distil_trials: P_b = 0 too from then on, so that the learner goes on as its plain
            off-policy base (a handoff); the backward trials' data after the gate was a
            suspect in the distilled BER's one collapse (``collapse.md``).
        fast: minibatches drawn from the buffers' storage (``replay.base.draw``); False:
            by TorchRL's ``sample``, the same batches.
    """

    def __init__(
        self,
        forward_replay: ReplayBuffer,
        backward_replay: ReplayBuffer,
        schedule: Schedule,
        *,
        trial_schedule: Schedule | None = None,
        episodes_per_epoch: int = 1,
        count: str = "episodes",
        generator: torch.Generator | None = None,
        mask_key: NestedKey = ("collector", "mask"),
        backward_key: NestedKey = ("ber", "backward"),
        batch_size: int | None = None,
        keys: list[NestedKey] | None = None,
        distil_at: float | None = None,
        distil_trials: bool = False,
        fast: bool = True,
    ) -> None:
        parts = _transform_parts(backward_replay)
        if not any(isinstance(part, BackStep) for part in parts):
            raise ValueError(
                "backward_replay must have a BackStep write-time transform "
                "(build it with make_backward_replay)"
            )
        if count not in COUNTS:
            raise ValueError(f"count must be one of {COUNTS}, got {count!r}")
        if distil_trials and distil_at is None:
            raise ValueError("distil_trials needs distil_at, the level that ends the trials")
        if episodes_per_epoch < 1:
            raise ValueError(f"episodes_per_epoch must be >= 1, got {episodes_per_epoch}")
        self.forward_replay = forward_replay
        self.backward_replay = backward_replay
        self.schedule = schedule
        self.trial_schedule = schedule if trial_schedule is None else trial_schedule
        self.episodes_per_epoch = episodes_per_epoch
        self.count = count
        self.generator = torch.Generator() if generator is None else generator
        self.mask_key = mask_key
        self.backward_key = backward_key
        self.batch_size = batch_size
        self.keys = keys
        self.fast = fast
        self.distil_at = distil_at
        self.distil_trials = distil_trials
        self.distilled_at: int | None = None  # the epoch after which R_b is no longer drawn
        self.twin_filter = next((p for p in parts if isinstance(p, TwinFilter)), None)
        self.goal_key = next(p for p in parts if isinstance(p, BackStep)).env.goal_key
        self.twin_goals = GoalCounts()  # the twins per goal: twins_top_goal
        self.set_epoch(0)

    # -- schedule ----------------------------------------------------------------

    def set_epoch(self, epoch: int) -> None:
        """Enter the loop's epoch ``epoch`` (from 1; 0 before training): P_{t,b} of its
        minibatches and P_b of each of its episodes, counted as ``count`` says."""
        if epoch < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        b = self.episodes_per_epoch
        if self.count == "episodes":
            last = paper_episode(epoch, b)
            episodes = [max(i, 0) for i in range(paper_episode(epoch - 1, b) + 1, last + 1)]
        else:
            last, episodes = epoch, [epoch]
        distilled = self.distilled_at is not None and epoch > self.distilled_at
        p_backward = 0.0 if distilled else self.schedule(last)
        # float32 like the draws, so that B = 1 draws exactly as a scalar P_b would; on the
        # CPU, as the generator's draws are on every device.
        p_trials = [self.trial_schedule(i) for i in episodes]
        p_trials = torch.tensor(p_trials, dtype=torch.float32, device="cpu")
        if distilled and self.distil_trials:
            p_trials = torch.zeros_like(p_trials)  # the draws are still made: same stream
        checked = {"p_backward": torch.tensor(p_backward, device="cpu"), "p_trial": p_trials}
        for key, p in checked.items():
            if not ((p >= 0) & (p <= 1)).all():
                raise ValueError(f"{key} must be in [0, 1], got {p.tolist()} at epoch {epoch}")
        self.epoch = epoch
        self.p_backward = p_backward
        if self.twin_filter is not None:
            self.twin_filter.recount()  # twins_dropped counts the epoch's twins
        self.p_trial = p_trials  # P_b per episode of the epoch ([B] or [1])

    def end_epoch(self, window: Sequence[float]) -> None:
        """The epoch's end: once the last ``EPISODE_WINDOW`` episodes' success (a full
        window, the paper's moving success) reaches ``distil_at``, R_b is drawn no more."""
        if self.distil_at is None or self.distilled_at is not None:
            return
        if len(window) >= EPISODE_WINDOW and sum(window) / len(window) >= self.distil_at:
            self.distilled_at = self.epoch

    def backward_trial_rows(self) -> torch.Tensor:
        """Which of the epoch's B episodes are followed by a backward trial (Algorithm 1,
        line 18): bool ``[B]``, each w.p. its P_b (one shared draw when counting epochs)."""
        draws = torch.rand(self.p_trial.shape, generator=self.generator, device="cpu")
        rows = draws < self.p_trial
        return rows.expand(self.episodes_per_epoch) if self.count == "epochs" else rows

    def epoch_figures(self) -> dict[str, float]:
        figures = {"p_backward": self.p_backward, "twins_top_goal": self.twin_goals.top_share()}
        if self.twin_filter is not None:
            figures["twins_dropped"] = self.twin_filter.dropped_share()
        return figures

    # -- writing -----------------------------------------------------------------

    def extend(self, trajectory: TensorDictBase) -> None:
        """Store a trajectory's real transitions in R_f and their back-stepped twins in R_b.

        ``trajectory`` is in TorchRL layout (``[T]`` or ``[B, T]``, time last); steps whose
        ``mask_key`` is False are dropped from both.
        """
        forward = trajectory.reshape(-1)
        mask = forward.get(self.mask_key, None)
        if mask is not None:
            forward = forward[mask.reshape(forward.shape[0], -1).all(-1)]
        if forward.shape[0]:
            self.forward_replay.extend(forward)
        written = self.backward_replay.extend(trajectory)
        if len(written):
            self.twin_goals.add(self.backward_replay.storage[written][self.goal_key])

    # -- sampling ----------------------------------------------------------------

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """A minibatch in which each transition is from R_b w.p. ``p_backward`` (S_t).

        The number from R_b is Binomial(batch_size, p_backward); draws that fall on an
        empty buffer go to the other one. R_b's rows come first, and each row's origin is
        written under ``backward_key``.
        """
        batch_size = self.batch_size if batch_size is None else batch_size
        if batch_size is None:
            raise ValueError("batch_size must be given here or to BERReplay")
        n_forward, n_backward = len(self.forward_replay), len(self.backward_replay)
        if not n_forward and not n_backward:
            raise RuntimeError("cannot sample: forward_replay and backward_replay are empty")
        draws = torch.rand(batch_size, generator=self.generator, device="cpu") < self.p_backward
        k = int(draws.sum())
        if not n_backward:
            k = 0
        elif not n_forward:
            k = batch_size
        shares = ((self.backward_replay, k), (self.forward_replay, batch_size - k))
        batch = _concatenate(
            [draw(replay, size, self.keys, self.fast) for replay, size in shares if size]
        )
        batch.set(self.backward_key, torch.arange(batch_size, device=batch.device) < k)
        return batch

    def __len__(self) -> int:
        return len(self.forward_replay) + len(self.backward_replay)

    # -- checkpoints -------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        return {
            "forward_replay": buffer_state(self.forward_replay),
            "backward_replay": buffer_state(self.backward_replay),
            "generator": self.generator.get_state(),
            "epoch": self.epoch,
            "distilled_at": self.distilled_at,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        # Without the write-time transform: R_b's BackStep must not run again on its twins.
        load_buffer_state(self.forward_replay, state_dict["forward_replay"])
        load_buffer_state(self.backward_replay, state_dict["backward_replay"])
        self.twin_goals = GoalCounts()  # counted again from what R_b holds
        stored = len(self.backward_replay.storage)
        if stored:
            self.twin_goals.add(self.backward_replay.storage[:stored][self.goal_key])
        self.generator.set_state(state_dict["generator"])
        self.distilled_at = state_dict.get("distilled_at")  # older checkpoints: not yet
        self.set_epoch(state_dict["epoch"])


def _concatenate(parts: list[TensorDictBase]) -> TensorDictBase:
    """One minibatch from the R_b and R_f parts, which must carry the same keys."""
    if len(parts) == 1:
        return parts[0]
    keys = [set(part.keys(True, True)) for part in parts]
    if keys[0] != keys[1]:
        raise ValueError(
            "samples of backward_replay and forward_replay carry different keys: "
            f"{sorted(map(str, keys[0] ^ keys[1]))}; give both buffers the same kind of "
            "sampler and data"
        )
    return torch.cat(parts, 0)


#: The former name (``from ber_torchrl.replay import BERReplayBuffer``), kept for code written
#: against it: the class composes two TorchRL replay buffers and is not one itself.
BERReplayBuffer = BERReplay
