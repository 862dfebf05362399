"""The reversibility study: stored twins re-stepped through the simulator (Eq. 2)."""

import torch

from ber_torchrl.validation.snake_reversibility import measure, random_episodes


def test_stored_twins_of_the_exact_map_undo_their_steps_better_than_the_papers():
    trajectory = random_episodes(batch=16, steps=12, seed=0)
    paper, exact = measure(trajectory, "paper"), measure(trajectory, "exact")
    assert exact["position"].median() < paper["position"].median()
    correlation = {
        name: torch.corrcoef(torch.stack([m["twin_turn"], m["simulated_turn"]]))[0, 1]
        for name, m in (("paper", paper), ("exact", exact))
    }
    assert correlation["exact"] > correlation["paper"]
