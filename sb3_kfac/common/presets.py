"""Named settings of PPOKFAC and ACKTR that differ from their defaults."""

from __future__ import annotations

from typing import Any


def report_settings() -> dict[str, Any]:
    """The keyword arguments that give PPOKFAC and ACKTR the settings of Song & Wu's report (sb3_kfac 0.2.0's
    defaults): the critic fitted jointly with the actor, in its K-FAC optimizer and trust region, δ = 0.002, the K-FAC
    step's ``kl_clip`` 0.01 (the report's code's), log_std preconditioned by its exact block, and GAE's λ 0.95 (the
    report names none; PPO's, where its code's is 0.97).

    ``PPOKFAC("MlpPolicy", env, **report_settings())``; with rl-zoo3:
    ``-params gae_lambda:0.95 critic_fit:"'joint'" adaptive_lr_kwargs:"dict(delta=0.002)"
    kfac_kwargs:"dict(free_curvature='exact', kl_clip=0.01)"``.
    (for the packaged MuJoCo entries, which set no other ``kfac_kwargs``: ``-params`` replaces an entry's whole
    ``kfac_kwargs``). The rest of the report's settings (η₀ 0.03, 2048 steps per update, 2 epochs for PPOKFAC and 1 for ACKTR,
    (64, 64) networks) are the defaults.

    :return: a new dict on each call, to pass as keyword arguments (and to update with your own)
    """
    return dict(
        critic_fit="joint",
        adaptive_lr_kwargs=dict(delta=0.002),
        kfac_kwargs=dict(free_curvature="exact", kl_clip=0.01),
        gae_lambda=0.95,
    )
