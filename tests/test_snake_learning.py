"""DDPG learns to reach a near fixed target within a small budget (seed 0).

The paper's target (0, 0.5) m takes thousands of episodes; this one, 6 cm ahead, takes a
few hundred, so the test fits the suite. (BER under the same budget is reported in
docs/results/snake/: its early half-share of back-stepped transitions turns the policy
backwards, so there is no BER twin of this test.)
"""

import csv

from ber_torchrl.training import train

BUDGET = [
    "task=fixed_target",
    "task.target=[0.06,0.0]",
    "task.max_steps=25",
    "task.num_envs=8",
    "epochs=40",
    "seed=0",
    "eval_episodes=20",
    "rerun.enabled=false",
]


def test_ddpg_improves_success_on_a_near_fixed_target(tmp_path, config_factory):
    summary = train(config_factory("algo=ddpg", *BUDGET), tmp_path, "ddpg")
    with (tmp_path / "metrics.csv").open() as f:
        success = [float(row["success"]) for row in csv.DictReader(f)]
    first, last = sum(success[:10]) / 10, sum(success[-10:]) / 10
    assert last >= first + 0.2 and summary["eval_success"] >= 0.9
