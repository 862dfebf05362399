"""Replay-buffer transforms: back-stepping (paper Sec. II-B) and the twin filter (Eq. 2)."""

from ber_torchrl.transforms.back_step import BackStep
from ber_torchrl.transforms.twin_filter import TwinFilter

__all__ = ["BackStep", "TwinFilter"]
