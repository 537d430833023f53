"""K-FAC for PyTorch, independent of SB3: layer helpers, factor math, registration and the optimizer."""

from sb3_kfac.kfac.factors import Factor, precondition
from sb3_kfac.kfac.layers import ModuleHelper, register_layer_helper
from sb3_kfac.kfac.optimizer import KFACOptimizer
from sb3_kfac.kfac.recording import CurvatureRecorder

__all__ = ["CurvatureRecorder", "Factor", "KFACOptimizer", "ModuleHelper", "precondition", "register_layer_helper"]
