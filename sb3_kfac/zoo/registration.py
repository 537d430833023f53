"""Make PPOKFAC, ACKTR and PPOSGD rl-zoo3 algorithms.

rl-zoo3 looks algorithms up in three module-level dicts: ``rl_zoo3.utils.ALGOS`` (train, enjoy, record_video,
push_to_hub, ... all import this one object), and ``rl_zoo3.hyperparams_opt``'s ``HYPERPARAMS_SAMPLER`` and
``HYPERPARAMS_CONVERTER`` (``-optimize`` and ``--trial-id``). Adding our entries to those objects registers
the algorithms everywhere at once, the way rl-zoo3's own entries are registered.
"""

from __future__ import annotations

from pathlib import Path

from rl_zoo3 import hyperparams_opt
from rl_zoo3.utils import ALGOS
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_kfac.acktr import ACKTR
from sb3_kfac.ppo_kfac import PPOKFAC
from sb3_kfac.ppo_sgd import PPOSGD
from sb3_kfac.zoo.hyperparams_opt import convert_kfac_params, sample_acktr_params, sample_ppokfac_params

#: the rl-zoo3 names of our algorithms
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppokfac": PPOKFAC, "acktr": ACKTR, "pposgd": PPOSGD}

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"


def hyperparams_path(algo: str) -> Path:
    """The packaged rl-zoo3 hyperparameter file of one of our algorithms.

    :param algo: ``"ppokfac"``, ``"acktr"`` or ``"pposgd"``
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"invalid algo={algo!r}; allowed: {sorted(ALGORITHMS)}")
    return HYPERPARAMS_DIR / f"{algo}.yml"


def register() -> None:
    """Add our algorithms, their samplers and converters to rl-zoo3's tables (idempotent)."""
    ALGOS.update(ALGORITHMS)
    hyperparams_opt.HYPERPARAMS_SAMPLER.update(
        # PPOSGD is SB3's PPO: rl-zoo3's PPO sampler searches its space
        {"ppokfac": sample_ppokfac_params, "acktr": sample_acktr_params, "pposgd": hyperparams_opt.sample_ppo_params}
    )
    hyperparams_opt.HYPERPARAMS_CONVERTER.update(
        {"ppokfac": convert_kfac_params, "acktr": convert_kfac_params, "pposgd": hyperparams_opt.convert_onpolicy_params}
    )
