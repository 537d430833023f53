"""rl-zoo3 integration: ``ppokfac``, ``acktr`` and ``pposgd`` as rl-zoo3 algorithms, with packaged hyperparameters.

Importing this package registers them in rl-zoo3's tables (see :func:`register`), so that rl-zoo3's own
``train``/``enjoy`` functions and :class:`~sb3_kfac.zoo.exp_manager.KFACExperimentManager` know them. The command
line is ``sb3-kfac train|enjoy ...`` or ``python -m sb3_kfac.zoo train|enjoy ...``.
"""

try:
    import rl_zoo3  # noqa: F401
except ImportError as error:  # pragma: no cover - depends on the install
    raise ImportError("sb3_kfac.zoo needs rl-zoo3: pip install 'sb3-kfac[zoo]'") from error

from sb3_kfac.zoo.registration import ALGORITHMS, hyperparams_path, register

register()

__all__ = ["ALGORITHMS", "hyperparams_path", "register"]
