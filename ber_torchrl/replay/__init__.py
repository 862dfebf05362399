"""BER's replay (R_f, R_b, S_t), the P_{t,b} schedules and HER built from the env contract."""

from ber_torchrl.replay.ber_replay import BERReplay, BERReplayBuffer, make_backward_replay
from ber_torchrl.replay.her import GoalHERReplayBuffer, make_her_replay, make_her_reward_fn
from ber_torchrl.replay.schedules import (
    SCHEDULES,
    Constant,
    ExponentialDecay,
    Linear,
    Schedule,
    Step,
    make_schedule,
)

__all__ = [
    "BERReplay",
    "BERReplayBuffer",
    "Constant",
    "ExponentialDecay",
    "GoalHERReplayBuffer",
    "Linear",
    "SCHEDULES",
    "Schedule",
    "Step",
    "make_backward_replay",
    "make_her_replay",
    "make_her_reward_fn",
    "make_schedule",
]
