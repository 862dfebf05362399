"""report preregistered: PLAN.md's endpoints and tests, on runs made up to show each rule."""

import numpy as np
import pytest

from ber_torchrl.report.preregistered import Endpoints, auc, collapsed, hypothesis_rows


def _run(task, arm, seed, steps_to_90=np.inf, tests=((), ()), final_steps=1000.0):
    return Endpoints(
        task=task,
        arm=arm,
        seed=seed,
        steps_to_50=np.inf,
        steps_to_90=steps_to_90,
        test_steps=np.asarray(tests[0], dtype=float),
        test_success=np.asarray(tests[1], dtype=float),
        final_steps=final_steps,
        collapsed=False,
        final_test=1.0,
        wall_s=1.0,
    )


def test_auc_is_linear_between_tests_and_constant_beyond_them():
    run = _run("t", "a", 0, tests=([100, 300], [0.2, 0.6]))
    # 0-100 at 0.2, 100-300 from 0.2 to 0.6, 300-400 at 0.6: 20 + 80 + 60 over 400
    assert auc(run, 400.0) == pytest.approx(160 / 400)


def test_auc_stops_at_its_width():
    run = _run("t", "a", 0, tests=([100, 300], [0.2, 0.6]))
    # 0-100 at 0.2, 100-200 from 0.2 to 0.4: 20 + 30 over 200
    assert auc(run, 200.0) == pytest.approx(50 / 200)


def test_a_run_collapses_below_0_2_after_reaching_0_5():
    assert collapsed(np.array([1.0] * 60 + [0.0] * 60))
    assert not collapsed(np.array([0.0] * 60 + [1.0] * 60))


def test_a_hypothesis_without_pairs_is_pending():
    rows = hypothesis_rows([_run("fetch_reach", "her", 100, steps_to_90=5000)])
    assert rows[0]["pairs"] == 0 and rows[0]["verdict"].startswith("pending")


def test_x_ahead_on_every_seed_is_supported():
    runs = []
    for seed in range(100, 108):
        runs.append(_run("fetch_reach", "her", seed, steps_to_90=5000 + seed))
        runs.append(_run("fetch_reach", "ber_her_rf", seed, steps_to_90=4000 + seed))
    (h1,) = [row for row in hypothesis_rows(runs) if row["hypothesis"] == "H1"]
    assert h1["pairs"] == 8 and float(h1["p"]) == pytest.approx(2 / 256, abs=1e-4)
    assert h1["verdict"] == "supported"


def test_an_unreached_x_against_reached_ys_is_contradicted():
    runs = []
    for seed in range(100, 108):
        runs.append(_run("fetch_reach", "her", seed, steps_to_90=5000))
        runs.append(_run("fetch_reach", "ber_her", seed))  # never reaches 90 %
    (h2,) = [row for row in hypothesis_rows(runs) if row["hypothesis"] == "H2"]
    assert h2["verdict"] == "contradicted"


def test_two_seeds_are_not_resolved():
    runs = [_run("fetch_reach", "her", s, steps_to_90=5000) for s in (100, 101)]
    runs += [_run("fetch_reach", "ber_her_rf", s, steps_to_90=4000) for s in (100, 101)]
    (h1,) = [row for row in hypothesis_rows(runs) if row["hypothesis"] == "H1"]
    assert h1["verdict"] == "not resolved"
