"""Fisher losses for SB3 actor-critic policies: the true Fisher of the policy plus a Gauss-Newton critic."""

from __future__ import annotations

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import Tensor

from sb3_kfac.kfac import CurvatureRecorder


def policy_forward(
    policy: ActorCriticPolicy, obs: PyTorchObs, curvature: CurvatureRecorder | None = None
) -> tuple[Distribution, Tensor]:
    """One forward pass of ``policy`` giving the action distribution and the values.

    The same pass serves the Fisher loss (inside ``record_curvature``) and the training loss, so each layer
    sees one forward and the recorded A factors belong to the activations the gradient is taken at.

    :param policy: the SB3 actor-critic policy
    :param obs: a batch of observations
    :param curvature: the recorder of the enclosing ``record_curvature`` block; with it, a state-independent
        ``log_std`` enters the distribution as a per-sample view so that its exact Fisher block is recorded
        from the ordinary backward pass
    """
    features = policy.extract_features(obs)
    if policy.share_features_extractor:
        latent_pi, latent_vf = policy.mlp_extractor(features)
    else:
        pi_features, vf_features = features
        latent_pi = policy.mlp_extractor.forward_actor(pi_features)
        latent_vf = policy.mlp_extractor.forward_critic(vf_features)
    values = policy.value_net(latent_vf).flatten()
    if curvature is not None and isinstance(policy.action_dist, DiagGaussianDistribution):
        mean_actions = policy.action_net(latent_pi)
        log_std = curvature.per_sample(policy.log_std, mean_actions.shape[0])
        return policy.action_dist.proba_distribution(mean_actions, log_std), values
    return policy._get_action_dist_from_latent(latent_pi), values


def sampled_fisher_losses(distribution: Distribution, values: Tensor, vf_fisher_coef: float) -> Tensor:
    """Per-sample Fisher losses ℓᵢ = −log π(ãᵢ | sᵢ) + c·(vᵢ − stopgrad(vᵢ + εᵢ))², ãᵢ ~ π(· | sᵢ), εᵢ ~ N(0, 1).

    Actions are sampled from the *current* distribution, so the gradient outer products estimate the true
    Fisher, not the empirical one (rollout actions are stale from the second epoch on). The critic term is
    the Gauss-Newton matrix of a unit-variance Gaussian output model, scaled by ``vf_fisher_coef`` c as in
    the ACKTR reference code.

    :param distribution: the policy's action distribution for the batch
    :param values: the critic's values for the batch, shape (B,)
    :param vf_fisher_coef: weight c ≥ 0 of the critic's Gauss-Newton term
    :return: per-sample losses, shape (B,)
    """
    with torch.no_grad():
        actions = distribution.sample()
        noisy_values = values + torch.randn_like(values)
    return -distribution.log_prob(actions) + vf_fisher_coef * (values - noisy_values).pow(2)
