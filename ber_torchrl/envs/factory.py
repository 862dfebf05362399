"""Build the env a task config names."""

from __future__ import annotations

from torchrl.envs import EnvBase

from ber_torchrl.config import BitFlipTaskConfig, SnakeTaskConfig, TaskConfig
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.envs.physics import PneumaticParams
from ber_torchrl.envs.snake import SoftSnakeEnv


def make_env(
    task: TaskConfig,
    batch_size: int,
    seed: int,
    device: str = "cpu",
    epochs: int = 1,
    evaluation: bool = False,
) -> EnvBase:
    """One batched env of ``batch_size`` copies of the task, seeded.

    ``epochs`` is the training length (the random-target curriculum spans it);
    ``evaluation`` draws test targets from the whole task (the snake's whole half ring).
    """
    if isinstance(task, BitFlipTaskConfig):
        return BitFlipEnv(
            task.n_bits, batch_size=batch_size, max_steps=task.max_steps, seed=seed, device=device
        )
    if isinstance(task, SnakeTaskConfig):
        return SoftSnakeEnv(
            batch_size=batch_size,
            task=task.name,
            target=tuple(task.target),
            params=PneumaticParams.from_config(task.robot),
            dt=task.dt,
            max_steps=task.max_steps,
            w_1=task.w_1,
            w_2=task.w_2,
            success_reward=task.success_reward,
            success_radius=task.success_radius,
            total_epochs=epochs,
            evaluation=evaluation,
            seed=seed,
            physics=task.physics,
            device=device,
        )
    raise NotImplementedError(f"task={task.name} has no env")
