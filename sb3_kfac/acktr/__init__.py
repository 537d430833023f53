"""ACKTR."""

from sb3_kfac.acktr.acktr import ACKTR

__all__ = ["ACKTR"]
