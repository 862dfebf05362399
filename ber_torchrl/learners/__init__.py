"""Off-policy learners assembled from TorchRL's modules, losses and target updaters.

Each factory (``make_dqn``, ``make_ddpg``…) takes the env and plain hyperparameters and
returns a :class:`Learner`; ``conf/algo/*.yaml`` name one by ``_target_`` (``algo.<base>``),
and ``ber_torchrl.build`` calls it with the config's values.
"""

from ber_torchrl.learners.base import Learner, action_space

__all__ = ["Learner", "action_space"]
