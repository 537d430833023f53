"""Each algorithm's default step of ``log_std``: ``free_curvature="auto"`` for PPOKFAC and ACKTR alike."""

from __future__ import annotations

import pytest

from sb3_kfac import ACKTR, PPOKFAC


@pytest.mark.parametrize("algo", [PPOKFAC, ACKTR])
@pytest.mark.parametrize(
    "kwargs, curvature, free_damping",
    [
        ({}, "damping", 0.2),  # MlpPolicy's log_std over its own damping
        (dict(use_sde=True), "exact", None),  # gSDE's log_std, which the ablation did not measure: its exact block
    ],
)
def test_the_default_steps_mlp_policy_s_log_std_by_its_own_damping_and_other_free_parameters_by_their_blocks(
    algo, kwargs, curvature, free_damping
):
    model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)
    assert (model.kfac_optimizer.free_curvature, model.kfac_optimizer.param_groups[0]["free_damping"]) == (
        curvature,
        free_damping,
    )
