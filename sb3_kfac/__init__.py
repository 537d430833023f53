"""sb3_kfac: Kronecker-factored natural-gradient optimization (K-FAC) for Stable-Baselines3."""

import os

from sb3_kfac.acktr import ACKTR
from sb3_kfac.common.callbacks import KLAdaptiveLR, VecNormalizeGuard
from sb3_kfac.common.presets import report_settings
from sb3_kfac.kfac import KFACOptimizer
from sb3_kfac.ppo_kfac import PPOKFAC
from sb3_kfac.ppo_sgd import PPOSGD

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file:
    __version__ = _file.read().strip()

__all__ = [
    "ACKTR",
    "KFACOptimizer",
    "KLAdaptiveLR",
    "PPOKFAC",
    "PPOSGD",
    "VecNormalizeGuard",
    "__version__",
    "report_settings",
]
