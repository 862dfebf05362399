"""benchmarks/roofline.py --quick runs to its end and prints one table per algorithm."""

from tests.cli import benchmark


def test_the_roofline_smoke_run_prints_every_table_and_ends():
    result = benchmark("roofline.py", "--quick")
    assert result.returncode == 0, result.stderr[-2000:]
    out = result.stdout
    for title in ("DQN, bit flip", "DDPG, snake", "TD3, snake", "SAC, snake", "BER's R_f + R_b"):
        assert f"### {title}" in out
    for row in ("ours:", "SB3:", "plain PyTorch:", "arithmetic alone:"):
        assert out.count(f"| {row}") == 5
    assert "torch threads: 1" in out
    assert "draw alone, BER: ms" in out
    assert out.rstrip().endswith("in all.")
