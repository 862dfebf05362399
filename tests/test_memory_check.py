"""A replay beyond the memory available is refused before any directory, exit code 6."""

import pytest

from ber_torchrl import memory_check
from ber_torchrl.launch import Exit
from ber_torchrl.memory_check import MemoryRefused, available_bytes, check_memory, replay_bytes
from tests.cli import train_cli
from tests.conftest import make_config

SMALL = ("task.n_bits=3", "algo.buffer_size=1000")


def test_a_replay_beyond_the_memory_available_is_refused_naming_algo_buffer_size(monkeypatch):
    config = make_config("algo=ber", *SMALL)
    needed = replay_bytes(config)[0]
    monkeypatch.setattr(memory_check, "available_bytes", lambda: needed - 1)
    with pytest.raises(MemoryRefused, match=r"^algo\.buffer_size: the replay needs about"):
        check_memory(config)


def _bytes_of_1000_more_slots(algo: str) -> int:
    small, big = (
        replay_bytes(make_config(f"algo={algo}", "task.n_bits=3", f"algo.buffer_size={n}"))[0]
        for n in (1000, 2000)
    )
    return big - small


def test_bers_two_buffers_count_twice():
    assert _bytes_of_1000_more_slots("ber") == 2 * _bytes_of_1000_more_slots("her")


def test_the_default_sizes_pass_on_this_machine():
    check_memory(make_config("algo=ber"))  # raises if refused


def test_train_py_refuses_a_buffer_twice_the_memory_available_before_any_directory(tmp_path):
    size = 2 * available_bytes()  # every transition is at least one byte
    result = train_cli(tmp_path / "run", *SMALL[:1], f"algo.buffer_size={size}")
    assert (result.returncode, result.stderr.count("\n")) == (Exit.OUT_OF_MEMORY, 1)
    assert result.stderr.startswith("error: algo.buffer_size: the replay needs about")
    assert not (tmp_path / "run").exists()
