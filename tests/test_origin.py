"""Runs say where they were made, and a branch that would not replay there is refused."""

import json
import os
import shutil

import pytest
import torch

from ber_torchrl.origin import ORIGIN_NAME, PINNED_DISPATCH, here, recorded, replay_obstacle
from tests.cli import finished_run, metrics, train_cli

PARENT = ["algo=ber", "task.n_bits=3", "epochs=6", "eval_episodes=0", "threads=1"]


@pytest.fixture(scope="module")
def parent(tmp_path_factory):
    return finished_run(tmp_path_factory.mktemp("parent"), *PARENT)


def _made_elsewhere(parent, tmp_path, **record):
    """A copy of ``parent`` whose origin.json says it ran with ``record``."""
    copy = tmp_path / "elsewhere"
    shutil.copytree(parent, copy)
    origin = json.loads((copy / ORIGIN_NAME).read_text())
    origin["segments"][0].update(record)
    (copy / ORIGIN_NAME).write_text(json.dumps(origin))
    return copy


def _refusal(tmp_path, parent):
    run_dir = tmp_path / "branch"
    result = train_cli(run_dir, f"branch={parent}", "branch_epoch=3")
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert not run_dir.exists()
    return result.stderr


def test_a_run_records_the_machine_and_versions_it_was_made_with(parent):
    (segment,) = json.loads((parent / ORIGIN_NAME).read_text())["segments"]
    assert segment == {"from_epoch": 0, **here()}
    assert {"cpu", "isa_flags", "kernel", "libc", "torch", "torchrl", "numba"} <= segment.keys()


def test_a_branch_of_a_run_made_on_another_instruction_set_is_refused_naming_it(tmp_path, parent):
    other = _made_elsewhere(
        parent, tmp_path, cpu="Intel Xeon", isa="0123456789ab", isa_flags=["avx2", "avx512f"]
    )
    assert "it ran on a CPU with avx2 avx512f (Intel Xeon, from epoch 0)" in _refusal(
        tmp_path, other
    )


def test_a_branch_of_a_run_made_with_another_torch_is_refused_naming_it(tmp_path, parent):
    other = _made_elsewhere(parent, tmp_path, torch="2.11.0")
    message = _refusal(tmp_path, other)
    assert f"it ran with torch 2.11.0 (from epoch 0), here {here()['torch']}" in message


def test_a_branch_of_a_run_of_unknown_origin_replays_and_is_checked(tmp_path, parent):
    (tmp_path / "old").mkdir()
    old = tmp_path / "old" / "run"
    shutil.copytree(parent, old)
    (old / ORIGIN_NAME).unlink()  # made before origin.json: the bit flip steps no kernel
    result = train_cli(tmp_path / "branch", f"branch={old}", "branch_epoch=3")
    assert result.returncode == 0, result.stderr[-2000:]


def test_a_fused_snake_run_made_before_the_kernels_own_sin_and_cos_would_not_replay(tmp_path):
    assert "the C library's sin and cos" in replay_obstacle(tmp_path, 5, kernel=True)
    assert replay_obstacle(tmp_path, 5, kernel=False) is None


def test_a_resume_on_another_machine_adds_a_record_from_its_epoch(tmp_path):
    (tmp_path / ORIGIN_NAME).write_text(recorded(tmp_path, 0))
    assert recorded(tmp_path, 7) == (tmp_path / ORIGIN_NAME).read_text()  # the same machine
    origin = json.loads(recorded(tmp_path, 0))
    origin["segments"][0]["numba"] = "0.1"
    (tmp_path / ORIGIN_NAME).write_text(json.dumps(origin))
    segments = json.loads(recorded(tmp_path, 7))["segments"]
    assert [s["from_epoch"] for s in segments] == [0, 7] and segments[1]["numba"] == here()["numba"]


def test_only_the_replayed_epochs_records_count(tmp_path, parent):
    origin = json.loads((parent / ORIGIN_NAME).read_text())
    origin["segments"].append({**origin["segments"][0], "from_epoch": 4, "torch": "2.11.0"})
    (tmp_path / ORIGIN_NAME).write_text(json.dumps(origin))
    assert replay_obstacle(tmp_path, 4, kernel=False) is None
    assert "torch 2.11.0 (from epoch 4)" in replay_obstacle(tmp_path, 5, kernel=False)


def test_a_branch_of_a_pinned_run_made_on_another_instruction_set_replays(
    tmp_path, parent, monkeypatch
):
    for key, value in PINNED_DISPATCH.items():
        monkeypatch.setenv(key, value)
    (tmp_path / ORIGIN_NAME).write_text(recorded(tmp_path, 0))
    origin = json.loads((tmp_path / ORIGIN_NAME).read_text())
    origin["segments"][0].update(isa="0123456789ab", isa_flags=["avx2", "avx512f"])
    (tmp_path / ORIGIN_NAME).write_text(json.dumps(origin))
    assert replay_obstacle(tmp_path, 5, kernel=True) is None
    monkeypatch.delenv("ATEN_CPU_CAPABILITY")
    assert "pinned (reproducible=true) dispatch" in replay_obstacle(tmp_path, 5, kernel=True)


#: Another CPU's MKL, oneDNN and C library, imitated here (validation/cpu_dispatch.py).
ELSEWHERE = {
    "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
    "DNNL_MAX_CPU_ISA": "SSE41",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA",
}


def test_a_reproducible_run_computes_the_same_under_another_cpus_dispatch(tmp_path):
    runs = {
        "pinned": ({}, ["reproducible=true"]),
        "pinned_elsewhere": (ELSEWHERE, ["reproducible=true"]),
        "host": ({}, []),
    }
    rows, run = {}, ["algo=dqn", "task.n_bits=4", "epochs=10", "eval_episodes=0", "threads=1"]
    for name, (env, extra) in runs.items():
        result = train_cli(
            tmp_path / name, *run, *extra, "rerun.enabled=false", env={**os.environ, **env}
        )
        assert result.returncode == 0, result.stderr[-2000:]
        rows[name] = metrics(tmp_path / name)
    assert json.loads((tmp_path / "pinned" / ORIGIN_NAME).read_text())["segments"][0]["pinned"]
    assert rows["pinned"] == rows["pinned_elsewhere"]
    if torch.backends.cpu.get_cpu_capability() != "DEFAULT":  # torch's own choice is pinned
        assert rows["pinned"] != rows["host"]
