"""Replay-buffer transforms: back-stepping (paper Sec. II-B)."""

from ber_torchrl.transforms.back_step import BackStep

__all__ = ["BackStep"]
