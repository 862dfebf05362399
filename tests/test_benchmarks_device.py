"""benchmarks/device_updates.py --quick runs to its end and prints its table."""

from tests.cli import benchmark


def test_the_device_benchmark_smoke_run_prints_a_row_per_algorithm_and_batch():
    result = benchmark("device_updates.py", "--quick", "--no-compile", "--device", "cpu")
    assert result.returncode == 0, result.stderr[-2000:]
    out = result.stdout
    assert "- device: cpu (CPU, one thread)" in out
    for algo in ("DQN, bit flip", "DDPG, snake"):
        for batch in ("256", "4,096"):
            assert f"| {algo} | {batch} | " in out
    assert out.count("| n/a | n/a |") == 4
