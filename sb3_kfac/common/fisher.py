"""Fisher losses for SB3 actor-critic policies: the true Fisher of the policy plus a Gauss-Newton critic."""

from __future__ import annotations

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution, StateDependentNoiseDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import Tensor, nn
from torch.distributions import Normal

from sb3_kfac.kfac import CurvatureRecorder


def policy_forward(
    policy: ActorCriticPolicy, obs: PyTorchObs, curvature: CurvatureRecorder | None = None
) -> tuple[Distribution, Tensor]:
    """One forward pass of ``policy`` giving the action distribution and the values.

    The same pass serves the Fisher loss (inside ``record_curvature``) and the training loss, so each layer
    sees one forward and the recorded A factors belong to the activations the gradient is taken at.

    :param policy: the SB3 actor-critic policy
    :param obs: a batch of observations
    :param curvature: the recorder of the enclosing ``record_curvature`` block; with it, ``log_std`` (of the
        diagonal Gaussian or of gSDE) enters the distribution as a per-sample view so that its exact Fisher
        block is recorded from the ordinary backward pass
    """
    features = policy.extract_features(obs)
    if policy.share_features_extractor:
        latent_pi, latent_vf = policy.mlp_extractor(features)
    else:
        pi_features, vf_features = features
        latent_pi = policy.mlp_extractor.forward_actor(pi_features)
        latent_vf = policy.mlp_extractor.forward_critic(vf_features)
    values = policy.value_net(latent_vf).flatten()
    # SB3's policies build the distribution from the latent only in this private method (no public one takes a latent)
    if curvature is None:
        return policy._get_action_dist_from_latent(latent_pi), values
    mean_actions = policy.action_net(latent_pi)
    if isinstance(policy.action_dist, DiagGaussianDistribution):
        log_std = curvature.per_sample(policy.log_std, mean_actions.shape[0])
        return policy.action_dist.proba_distribution(mean_actions, log_std), values
    if isinstance(policy.action_dist, StateDependentNoiseDistribution):
        return _per_sample_sde_distribution(policy.action_dist, mean_actions, policy.log_std, latent_pi, curvature), values
    return policy._get_action_dist_from_latent(latent_pi), values


def _per_sample_sde_distribution(
    dist: StateDependentNoiseDistribution,
    mean_actions: Tensor,
    log_std: nn.Parameter,
    latent_sde: Tensor,
    curvature: CurvatureRecorder,
) -> StateDependentNoiseDistribution:
    """gSDE's ``proba_distribution`` with ``log_std`` as a per-sample view.

    gSDE's variance σ²ᵢⱼ = Σₖ zᵢₖ² σ(θ)ₖⱼ² mixes ``log_std`` θ with the latent features zᵢ through a matrix
    product, so the parameter does not broadcast over the batch; computed with a (B, *θ.shape) view instead
    (B·k·j multiply-adds, as cheap as the product), the view's gradient rows are the per-sample gradients.
    """
    # what SB3's proba_distribution stores (its sample() and log_prob() read it back), in the same private attribute
    dist._latent_sde = latent_sde if dist.learn_features else latent_sde.detach()
    std = dist.get_std(curvature.per_sample(log_std, mean_actions.shape[0]))  # (B, k, j)
    variance = torch.einsum("bk,bkj->bj", dist._latent_sde**2, std**2)
    dist.distribution = Normal(mean_actions, torch.sqrt(variance + dist.epsilon))
    return dist


def sampled_fisher_losses(distribution: Distribution, values: Tensor, vf_fisher_coef: float) -> Tensor:
    """Per-sample Fisher losses ℓᵢ = −log π(ãᵢ | sᵢ) + c·(vᵢ − stopgrad(vᵢ + εᵢ))², ãᵢ ~ π(· | sᵢ), εᵢ ~ N(0, 1).

    Actions are sampled from the *current* distribution, so the gradient outer products estimate the true
    Fisher, not the empirical one (rollout actions are stale from the second epoch on). The critic term
    records 4c² times the Gauss-Newton matrix JᵀJ of the values (c = ``vf_fisher_coef``; the gradient of
    c·(v − (v + ε))² is −2cε·J), as the ACKTR reference code's does.

    :param distribution: the policy's action distribution for the batch
    :param values: the critic's values for the batch, shape (B,)
    :param vf_fisher_coef: weight c ≥ 0 of the critic's Gauss-Newton term
    :return: per-sample losses, shape (B,)
    """
    with torch.no_grad():
        if isinstance(distribution, StateDependentNoiseDistribution):
            # gSDE's sample() draws from one exploration matrix shared by the batch: correlated across states.
            # The Fisher needs independent draws from each state's marginal, the Gaussian it defines.
            actions = distribution.distribution.sample()
            if distribution.bijector is not None:
                actions = distribution.bijector.forward(actions)
        else:
            actions = distribution.sample()
    return -distribution.log_prob(actions) + vf_fisher_coef * critic_fisher_losses(values)


def critic_fisher_losses(values: Tensor) -> Tensor:
    """Per-sample Gauss-Newton losses of the critic, (vᵢ − stopgrad(vᵢ + εᵢ))², εᵢ ~ N(0, 1), as the ACKTR code
    samples them: their gradient −2εᵢ·Jᵢ records 4·JᵀJ, four times the Fisher of a unit-variance Gaussian output
    model of the values (a factor that the damping meets as a quarter of its value).

    :param values: the critic's values for the batch, shape (B,)
    :return: per-sample losses, shape (B,)
    """
    with torch.no_grad():
        noisy_values = values + torch.randn_like(values)
    return (values - noisy_values).pow(2)
