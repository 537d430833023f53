"""Optuna samplers over the K-FAC knobs, in rl-zoo3's sampler/converter form.

A sampler draws named values from the trial; its converter turns them into constructor keywords (it is also
what ``--trial-id`` applies to a stored trial). The searched knobs are the ones the report varies or fixes by
hand: the initial learning rate η₀ (adapted afterwards), the trust-region target δ of the KL-adaptive rule,
K-FAC's damping and KL clip, the epochs over each batch (PPOKFAC) and the batch of one update
(``n_steps`` per environment; each K-FAC step takes the whole batch, as in the report). Everything else
comes from the YAML entry; the sampled ``kfac_kwargs`` and ``adaptive_lr_kwargs`` keys are merged into the
entry's (see ``KFACExperimentManager``). With ``free_curvature="damping"`` and ``free_damping`` None (the report's
code's) the damping also sets how fast ``log_std`` moves (its step is its gradient over the damping), so its range
spans that speed too; PPOKFAC's default (``free_damping`` 0.2) keeps ``log_std``'s step apart from the sampled damping.
"""

from __future__ import annotations

from typing import Any

import optuna


def _sample_kfac_knobs(trial: optuna.Trial) -> dict[str, Any]:
    # From 2**8 = 256 to 2**12 = 4096 steps per environment and update
    n_steps_pow = trial.suggest_int("n_steps_pow", 8, 12)
    trial.set_user_attr("n_steps", 2**n_steps_pow)
    return {
        "n_steps_pow": n_steps_pow,
        "learning_rate": trial.suggest_float("learning_rate", 1e-3, 0.3, log=True),
        "delta": trial.suggest_float("delta", 2e-4, 2e-2, log=True),
        "damping": trial.suggest_float("damping", 1e-4, 1e-1, log=True),
        "kl_clip": trial.suggest_float("kl_clip", 1e-3, 1e-1, log=True),
    }


def convert_kfac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """Constructor keywords from the values :func:`sample_acktr_params` or :func:`sample_ppokfac_params` drew.

    :param sampled_params: the trial's parameters
    """
    hyperparams = {
        "n_steps": 2 ** sampled_params["n_steps_pow"],
        "learning_rate": sampled_params["learning_rate"],
        "adaptive_lr_kwargs": {"delta": sampled_params["delta"]},
        "kfac_kwargs": {"damping": sampled_params["damping"], "kl_clip": sampled_params["kl_clip"]},
    }
    if "n_epochs" in sampled_params:  # PPOKFAC's
        hyperparams["n_epochs"] = sampled_params["n_epochs"]
    return hyperparams


def sample_acktr_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sampler for ACKTR: η₀, δ, damping, KL clip and the batch of one update.

    :param trial: the Optuna trial
    :param n_actions: unused (rl-zoo3's sampler signature)
    :param n_envs: unused (rl-zoo3's sampler signature)
    :param additional_args: unused (rl-zoo3's sampler signature)
    """
    return convert_kfac_params(_sample_kfac_knobs(trial))


def sample_ppokfac_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sampler for PPOKFAC: ACKTR's knobs and the number of epochs over each batch.

    :param trial: the Optuna trial
    :param n_actions: unused (rl-zoo3's sampler signature)
    :param n_envs: unused (rl-zoo3's sampler signature)
    :param additional_args: unused (rl-zoo3's sampler signature)
    """
    sampled = _sample_kfac_knobs(trial)
    sampled["n_epochs"] = trial.suggest_categorical("n_epochs", [1, 2, 4, 8])
    return convert_kfac_params(sampled)
