"""Build the env a task config names."""

from __future__ import annotations

from torchrl.envs import EnvBase

from ber_torchrl.config import BitFlipTaskConfig, TaskConfig
from ber_torchrl.envs import BitFlipEnv


def make_env(task: TaskConfig, batch_size: int, seed: int, device: str = "cpu") -> EnvBase:
    """One batched env of ``batch_size`` copies of the task, seeded."""
    if isinstance(task, BitFlipTaskConfig):
        return BitFlipEnv(
            task.n_bits, batch_size=batch_size, max_steps=task.max_steps, seed=seed, device=device
        )
    raise NotImplementedError(f"task={task.name} has no env yet")
