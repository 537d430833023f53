"""How the actor's K-FAC steps the policy's free parameters: ``free_curvature="auto"`` resolved for a policy."""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import Any

from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from sb3_kfac.common.checks import check
from sb3_kfac.kfac.optimizer import FREE_CURVATURES
from sb3_kfac.kfac.registration import register

# free_curvature's values in the actor's kfac_kwargs: the optimizer's, and "auto"
FREE_CURVATURE_CHOICES = ("auto", *FREE_CURVATURES)

# log_std's own damping where "auto" steps it by its gradient over a damping: about 10 times as far as its exact block
# (F = 2 per dimension); the ablation's seventh round (docs/ablation.md)
AUTO_FREE_DAMPING = 0.2


def check_free_curvature(algorithm: str, value: Any, name: str = "kfac_kwargs") -> None:
    """A clear error for a free_curvature the algorithm does not take: the actor's ``kfac_kwargs`` take "auto" as well
    as the optimizer's values, the critic's (``critic_kfac_kwargs``: no log_std) the optimizer's alone.

    :param algorithm: the algorithm's name, for the message
    :param value: the value given
    :param name: ``"kfac_kwargs"`` or ``"critic_kfac_kwargs"``
    """
    allowed = FREE_CURVATURE_CHOICES if name == "kfac_kwargs" else FREE_CURVATURES
    note = "" if name == "kfac_kwargs" else " ('auto' is kfac_kwargs' only)"
    check(algorithm, f"{name} free_curvature", value, value in allowed, f"one of {allowed}{note}")


def resolve_free_curvature(
    policy: ActorCriticPolicy, kfac_kwargs: dict[str, Any], params: Iterable[nn.Parameter] | None = None
) -> dict[str, Any]:
    """``kfac_kwargs`` with ``free_curvature="auto"`` resolved for ``policy``: where the one free parameter is a
    Gaussian policy's state-independent ``log_std`` (SB3's ``MlpPolicy``, ``CnnPolicy`` or ``MultiInputPolicy`` on a
    Box action space; the ablation measured ``MlpPolicy``'s), ``"damping"`` with ``free_damping`` 0.2 unless one is
    given; wherever else (gSDE's ``log_std``, a norm layer in a features extractor, no free parameter at all),
    ``"exact"``. Other values are returned as they are.

    :param policy: the policy whose parameters the optimizer steps
    :param kfac_kwargs: the actor's K-FAC settings
    :param params: the parameters the optimizer owns (None: all of the policy's)
    :return: the settings to build the optimizer with
    """
    if kfac_kwargs.get("free_curvature") != "auto":  # a zip of 0.2.0 holds none: the optimizer's default, as it ran
        return kfac_kwargs
    with warnings.catch_warnings():
        # the optimizer's own registration names the modules it cannot factor
        warnings.filterwarnings("ignore", message="KFACOptimizer:")
        free = [helper.params[0] for helper in register(policy, kfac_kwargs["max_dense_dim"], params).free_helpers]
    log_std = getattr(policy, "log_std", None)
    if isinstance(policy.action_dist, DiagGaussianDistribution) and len(free) == 1 and free[0] is log_std:
        free_damping = AUTO_FREE_DAMPING if kfac_kwargs["free_damping"] is None else kfac_kwargs["free_damping"]
        return {**kfac_kwargs, "free_curvature": "damping", "free_damping": free_damping}
    return {**kfac_kwargs, "free_curvature": "exact"}
