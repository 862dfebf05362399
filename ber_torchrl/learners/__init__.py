"""Off-policy learners assembled from TorchRL's modules, losses and target updaters."""

from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.factory import make_learner

__all__ = ["Learner", "make_learner"]
