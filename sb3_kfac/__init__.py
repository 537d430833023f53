"""sb3_kfac: Kronecker-factored natural-gradient optimization (K-FAC) for Stable-Baselines3."""

import os

from sb3_kfac.kfac import KFACOptimizer

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file:
    __version__ = _file.read().strip()

__all__ = ["KFACOptimizer", "__version__"]
