"""``device=…``: a run's learner, replays and env tensors on one device, the snake's fused
physics on the CPU, evaluation on the CPU. The GPU cases skip where torch sees no GPU; the
audit of the package's own tensor factories runs everywhere."""

from dataclasses import replace

import pytest
import torch

from ber_torchrl.build import build_parts, env_from_config
from ber_torchrl.checkpoint import read_checkpoint, restore_checkpoint
from ber_torchrl.envs.physics.fused import fused_period
from ber_torchrl.envs.physics.params import PneumaticParams
from ber_torchrl.training import train
from tests.devices import DEVICES, GPU, UndevicedFactories, off_device

SHORT = (
    "epochs=3",
    "eval_episodes=2",
    "rerun.enabled=false",
    "snapshot_epochs=[1]",
    "algo.warmup_epochs=1",
    "algo.updates_per_epoch=2",
    "algo.batch_size=8",
    "algo.hidden_sizes=[16]",
    "algo.buffer_size=2000",
)
SNAKE = ("task.num_envs=2", "task.max_steps=3")
#: A run of each learner and replay kind: the bit flip; the snake's fused and torch physics.
RUNS = {
    "dqn_ber_bitflip": ("task=bitflip", "algo=ber"),
    "dqn_ber_her_bitflip": ("task=bitflip", "algo=ber_her"),
    "ddpg_ber_snake": ("task=random_target", "algo=ber", *SNAKE),
    "ddpg_her_snake_reference_physics": (
        "task=random_target",
        "algo=her",
        "task.physics=reference",
        *SNAKE,
    ),
    "td3_snake": ("task=random_target", "algo=td3", *SNAKE),
    "sac_snake": ("task=random_target", "algo=sac", *SNAKE),
    "ppo_snake": ("task=random_target", "algo=ppo", *SNAKE),
}


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("run", sorted(RUNS))
def test_a_runs_networks_replays_and_batches_live_on_its_device(
    config_factory, run, device, tmp_path
):
    config = config_factory(*SHORT, *RUNS[run], f"device={device}")
    learner, replay, env = build_parts(config)
    device = torch.device(device)
    assert off_device(learner, device) == []
    summary = train(config, tmp_path, bar=False)
    assert summary["epochs"] == 3
    learner, replay, env = build_parts(config)
    state = read_checkpoint(tmp_path, config)
    restore_checkpoint(state, learner, replay, env, tmp_path)
    assert off_device(learner, device) == []
    assert replay.sample().device == device
    assert env.reset().device == device


@pytest.mark.parametrize("run", sorted(RUNS))
def test_the_package_names_the_device_of_every_tensor_it_makes(config_factory, run, tmp_path):
    config = config_factory(*SHORT, *RUNS[run])
    audit = UndevicedFactories()
    with audit:
        train(config, tmp_path, bar=False)
        train(replace(config, epochs=4), tmp_path, resume=True, bar=False)
    assert not audit.sites, "tensors made with no device: " + ", ".join(sorted(audit.sites))


@pytest.mark.parametrize("device", DEVICES)
def test_the_fused_kernel_returns_on_the_state_device_what_it_computes_on_the_cpu(device):
    params, g = PneumaticParams(), torch.Generator().manual_seed(0)
    b_a, b_a_pre = (params.b_m * (2 * torch.rand(4, 2, generator=g) - 1) for _ in range(2))
    c = torch.tensor([1.0, -1.0, 1.0, -1.0])
    state = torch.zeros(4, 6)
    on_cpu = fused_period(b_a, b_a_pre, c, state, 0.04, params)
    moved = [x.to(device) for x in (b_a, b_a_pre, c, state)]
    out = fused_period(*moved, 0.04, params)
    assert out.device == torch.device(device)
    assert torch.equal(out.cpu(), on_cpu)


@GPU
@pytest.mark.parametrize("task", ["random_target", "bitflip"])
def test_an_env_draws_the_same_starts_and_goals_on_every_device(config_factory, task):
    config = config_factory(f"task={task}")
    on = {
        device: env_from_config(config.task, 4, seed=3, device=device).reset()
        for device in ("cpu", "cuda")
    }
    assert on["cuda"].device.type == "cuda"
    env = env_from_config(config.task, 4, seed=3)
    for key in (env.state_key, env.goal_key):
        assert torch.equal(on["cuda"][key].cpu(), on["cpu"][key])


@GPU
def test_a_gpu_runs_checkpoint_resumes_on_the_cpu(config_factory, tmp_path):
    config = config_factory(*SHORT, *RUNS["ddpg_ber_snake"], "device=cuda")
    train(config, tmp_path, bar=False)
    summary = train(replace(config, epochs=4, device="cpu"), tmp_path, resume=True, bar=False)
    assert summary["epochs"] == 4
