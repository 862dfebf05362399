"""BER's replay (R_f, R_b, S_t), the P_{t,b} schedules and HER built from the env contract.

The names load on first use (``ber_torchrl.lazy``), so that ``schedules`` stays torch-free.
"""

from ber_torchrl.lazy import lazy_exports

_EXPORTS = {
    "BERReplay": "ber_torchrl.replay.ber_replay",
    "BERReplayBuffer": "ber_torchrl.replay.ber_replay",
    "make_backward_replay": "ber_torchrl.replay.ber_replay",
    "GoalHERReplayBuffer": "ber_torchrl.replay.her",
    "make_her_replay": "ber_torchrl.replay.her",
    "make_her_reward_fn": "ber_torchrl.replay.her",
    "SCHEDULES": "ber_torchrl.replay.schedules",
    "Constant": "ber_torchrl.replay.schedules",
    "ExponentialDecay": "ber_torchrl.replay.schedules",
    "Linear": "ber_torchrl.replay.schedules",
    "Schedule": "ber_torchrl.replay.schedules",
    "Step": "ber_torchrl.replay.schedules",
    "make_schedule": "ber_torchrl.replay.schedules",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
