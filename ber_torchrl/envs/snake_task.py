"""The soft snake's navigation tasks (paper Sec. III-C-2 and III-C-3) and their defaults.

Torch-free on purpose: :class:`~ber_torchrl.envs.snake.SoftSnakeEnv` takes its defaults from
:data:`TASK_DEFAULTS`, and the run config (``ber_torchrl.config.SnakeTaskConfig``) mirrors
them and reads its name lists from here before torch is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass

#: fixed_target: one target (Sec. III-C-2); random_target: a new one per episode on the
#: half ring of :data:`RING_RADII`, widening by a curriculum (Sec. III-C-3).
TASKS = ("fixed_target", "random_target")
#: Half ring of the random targets (Sec. III-C-3): d ∈ [0.3, 1] m, α ∈ [0, π].
RING_RADII = (0.3, 1.0)
#: f of the snake, ``SoftSnakeEnv(back_step=...)``: paper (b_t, −c) | exact (b_{t−1}, −c).
BACK_STEPS = ("paper", "exact")


@dataclass(frozen=True)
class SnakeTask:
    """What a snake task sets besides the robot (``physics.params.PneumaticParams``)."""

    name: str = "fixed_target"
    target: tuple[float, float] = (0.0, 0.5)  # fixed_target's target (m), Sec. III-C-2
    max_steps: int = 150  # periods (1 s each) before truncation
    dt: float = 0.04  # the simulator's RK4 step (s), from the convergence study
    physics: str = "fused"  # a name of ``physics.params.SIMULATORS``
    w_1: float = -0.15  # weight of the distance ratio ΔL/ΔL_0, Eq. 13
    w_2: float = -1.0  # weight of the heading error 2Δθ_r/π, Eq. 13
    success_reward: float = 50.0  # R_g, Eq. 13
    success_radius: float = 0.03  # ε (m): the goal is reached within it
    back_step: str = "paper"  # f, a name of BACK_STEPS


TASK_DEFAULTS = SnakeTask()
