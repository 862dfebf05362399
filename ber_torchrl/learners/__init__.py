"""Off-policy learners assembled from TorchRL's modules, losses and target updaters.

Each factory takes plain hyperparameters; ``ber_torchrl.build`` turns a run's config into them.
"""

from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.factory import LEARNERS, action_space, make_learner

__all__ = ["LEARNERS", "Learner", "action_space", "make_learner"]
