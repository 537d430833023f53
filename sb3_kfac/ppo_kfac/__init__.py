"""PPOKFAC."""

from sb3_kfac.ppo_kfac.ppo_kfac import PPOKFAC

__all__ = ["PPOKFAC"]
