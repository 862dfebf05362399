"""A replay that cannot fit in memory, refused before any directory or buffer (exit code 6).

A buffer bigger than RAM but within virtual memory is taken by the allocator and filled
page by page, until the kernel's OOM killer ends the run minutes later. :func:`check_memory`
compares an estimate of the replay's bytes with the memory available now (``/proc/meminfo``'s
``MemAvailable``) first. The estimate is from below: the slots the replay holds (R_f and R_b:
twice ``algo.buffer_size`` for BER, once for ``uniform`` and ``her``, PPO's batch for
``on_policy``), one minibatch (``algo.batch_size``) and one trial (``task.num_envs`` ×
``max_steps``), each slot the bytes of one transition as the env's specs give it
(``env.fake_tensordict()``: the observation, the action and the next step's entries). What a
learner adds to a stored step (its action values, log-probabilities), the networks and torch
itself are left out, so a run the check passes may still run out (exit code 6 at allocation).
Only a run on the CPU is checked: a GPU's replay lives in its own memory.
"""

from __future__ import annotations

import os
from pathlib import Path

from ber_torchrl.config import Config
from ber_torchrl.config.algos import ON_POLICY
from ber_torchrl.launch import Exit, LaunchError


class MemoryRefused(LaunchError):
    """The replay's estimate is more than the memory available; the message names the sizes."""

    exit_code = Exit.OUT_OF_MEMORY


def available_bytes() -> int | None:
    """The memory available to a new allocation without swapping (Linux's ``MemAvailable``;
    elsewhere the free pages), or None where neither is known."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        return None


def replay_bytes(config: Config) -> tuple[int, str, str]:
    """The estimate of the replay's bytes (module docstring), the key that sizes it most
    (``algo.buffer_size``; PPO's: ``task.num_envs``) and how it was counted."""
    # torch loads here, as check_env loads it
    from ber_torchrl.build import back_steps_replay, env_from_config

    algo, task = config.algo, config.task
    env = env_from_config(task, 1, config.seed, epochs=config.span)
    transition = env.fake_tensordict().bytes()
    trial = task.num_envs * env.max_steps
    if algo.replay["_target_"] == ON_POLICY:
        key, slots, held = "task.num_envs", trial * (algo.warmup_epochs + 1), "PPO's batch"
    else:
        buffers = 2 if back_steps_replay(algo) else 1  # R_f and R_b
        key, slots = "algo.buffer_size", buffers * algo.buffer_size
        held = f"{buffers} × {algo.buffer_size} slots"
    needed = (slots + algo.batch_size + trial) * transition
    return needed, key, f"{held}, a batch and a trial, of {transition} B each"


def check_memory(config: Config) -> None:
    """Refuse (:class:`MemoryRefused`) a CPU run whose replay's estimate is more than the
    memory available; nothing is built but one copy of the env."""
    available = available_bytes()
    if config.device != "cpu" or available is None:
        return
    needed, key, counted = replay_bytes(config)
    if needed > available:
        raise MemoryRefused(
            f"{key}: the replay needs about {needed / 2**30:.1f} GiB (an estimate from below: "
            f"{counted}), more than the {available / 2**30:.1f} GiB available (MemAvailable); "
            "lower algo.buffer_size, algo.batch_size or task.num_envs"
        )
