"""Each algorithm's default step of ``log_std``: PPOKFAC's ``free_curvature="auto"``, ACKTR's exact block."""

from __future__ import annotations

import pytest

from sb3_kfac import ACKTR, PPOKFAC


@pytest.mark.parametrize(
    "kwargs, curvature, free_damping",
    [
        ({}, "damping", 0.2),  # MlpPolicy's log_std over its own damping
        (dict(use_sde=True), "exact", None),  # gSDE's log_std, which the ablation did not measure: its exact block
    ],
)
def test_ppokfac_s_default_is_auto_and_acktr_s_the_exact_block(kwargs, curvature, free_damping):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)
    assert (model.kfac_optimizer.free_curvature, model.kfac_optimizer.param_groups[0]["free_damping"]) == (
        curvature,
        free_damping,
    )
    acktr = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)
    assert (acktr.kfac_optimizer.free_curvature, acktr.kfac_optimizer.param_groups[0]["free_damping"]) == ("exact", None)
