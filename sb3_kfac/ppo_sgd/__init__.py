"""PPOSGD."""

from sb3_kfac.ppo_sgd.ppo_sgd import PPOSGD

__all__ = ["PPOSGD"]
