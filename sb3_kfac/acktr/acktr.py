"""ACKTR: A2C with Kronecker-factored trust-region natural gradients (Wu et al. 2017), as the report runs it."""

from __future__ import annotations

import warnings
from typing import Any, ClassVar, TypeVar

import torch
from stable_baselines3 import A2C
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy, BasePolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from torch import Tensor

from sb3_kfac.common.distributed import Distributed
from sb3_kfac.common.kfac_update import KFACAlgorithm, batch_actions

SelfACKTR = TypeVar("SelfACKTR", bound="ACKTR")


class ACKTR(KFACAlgorithm, A2C):
    """Actor-critic with one K-FAC trust-region step per rollout, and the report's KL-adaptive learning rate.

    Every keyword of SB3's :class:`~stable_baselines3.A2C` is accepted with its meaning; the defaults are the
    report's ACKTR, which is PPOKFAC with one epoch (2048 samples per update, η₀ = 0.03, GAE λ = 0.95 where PPOKFAC's
    is 0.97 since 0.8.0, normalized advantages), except where the ablation chose otherwise (δ = 0.01, the critic
    fitted apart by Adam, ``MlpPolicy``'s ``log_std`` stepped by its gradient over a damping of its own, 0.2; the
    report's are :func:`~sb3_kfac.report_settings`). ``use_rms_prop`` and ``rms_prop_eps`` do not apply: a warning says so
    and K-FAC is used.

    :param policy: the policy model (MlpPolicy, CnnPolicy, MultiInputPolicy, or an ActorCriticPolicy subclass)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param learning_rate: the initial learning rate η₀, adapted after each update when ``adaptive_lr``;
        with ``adaptive_lr=False``, a constant or a schedule of the remaining progress as in SB3
    :param n_steps: steps per environment per update (the batch is n_steps * n_envs)
    :param gamma: discount factor
    :param gae_lambda: GAE λ (1.0: the classic advantage estimator)
    :param ent_coef: entropy coefficient of the loss
    :param vf_coef: value-function coefficient of the loss (``critic_fit="joint"`` only: a critic fitted apart
        has a loss of its own; another value then gets a warning)
    :param max_grad_norm: clip the gradient to this norm before K-FAC preconditions it; None (the default):
        no clipping: the trust region (``kfac_kwargs['kl_clip']``) scales each step's new direction (with the
        default heavy-ball momentum, ``dampening`` 0, the step itself can reach 1 / (1 − momentum) times that)
    :param rms_prop_eps: not used (A2C's RMSprop ε); a non-default value gets a warning
    :param use_rms_prop: not used (K-FAC replaces RMSprop); True gets a warning
    :param use_sde: use generalized State Dependent Exploration (gSDE)
    :param sde_sample_freq: sample a new gSDE noise matrix every n steps (-1: only at the rollout's start)
    :param rollout_buffer_class: rollout buffer class (None: chosen from the observation space)
    :param rollout_buffer_kwargs: keyword arguments of the rollout buffer
    :param normalize_advantage: normalize the advantages of the batch
    :param stats_window_size: episodes averaged for the rollout logs
    :param tensorboard_log: TensorBoard log folder (None: no logging)
    :param policy_kwargs: keyword arguments of the policy; ``optimizer_class`` and ``optimizer_kwargs`` are
        not used (K-FAC is configured by ``kfac_kwargs``)
    :param verbose: 0 none, 1 info, 2 debug
    :param seed: random seed
    :param device: the torch device (cpu, cuda, auto)
    :param vf_fisher_coef: weight of the critic's Gauss-Newton term in the Fisher loss (≥ 0; with
        ``critic_fit="joint"`` only: a critic fitted apart has its own)
    :param adaptive_lr: adapt η after each update from its KL (:class:`~sb3_kfac.KLAdaptiveLR`)
    :param adaptive_lr_kwargs: keyword arguments of :class:`~sb3_kfac.KLAdaptiveLR`: ``delta`` (δ, 0.01; the
        report's is 0.002, see :func:`~sb3_kfac.report_settings`; or a schedule of ``progress_remaining``, e.g. SB3's
        ``LinearSchedule(0.02, 0.0, 1.0)``), ``factor`` (1.5), ``min_lr`` (1e-8), ``max_lr`` (1.0)
    :param kfac_kwargs: keyword arguments of the actor's :class:`~sb3_kfac.KFACOptimizer` other than ``lr``: defaults momentum
        0.9, stat_decay 0.99, damping 1e-2, kl_clip 1e-2, weight_decay 3e-4, inv_update_freq 2, max_dense_dim 1024,
        float32_eigh_dim 256, eigh_async False, dampening 0, free_curvature "auto" (a Gaussian policy's
        state-independent log_std, MlpPolicy's, stepped by its gradient over ``free_damping``, 0.2 where None; any
        other free parameters by their exact Fisher blocks; before 0.8.0: "exact"), "exact" (every free parameter by
        its exact block) or "damping" (by its gradient over ``free_damping``, as the report's code does with the
        damping), weight_decay_mode "gradient", free_damping None (the free parameters' own damping; None:
        ``damping``, and 0.2 where "auto" steps log_std by its damping)
    :param critic_fit: how the critic is fitted: ``"kfac"`` (its own K-FAC optimizer, whole-batch steps, after
        the actor's update, as the report's code fits it), ``"adam"`` (Adam on minibatches, as SB3's PPO fits it,
        in fewer and larger ones, its gradient clipped at norm 0.5 as PPO's default clips it, whatever ``max_grad_norm``),
        ``"joint"`` (its loss in the training loss, its blocks in the actor's K-FAC optimizer and trust region:
        the report's description and sb3_kfac 0.2.0's) or ``"auto"`` (the default: ``"adam"``, before 0.8.0
        ``"kfac"``; ``"joint"`` where the critic shares parameters with the actor, as a shared CNN does)
    :param critic_learning_rate: the critic's learning rate (None: 0.1 for "kfac", 3e-3 for "adam")
    :param n_critic_epochs: the critic's passes over the rollout per update (None: 5 for "kfac", 5 for "adam")
    :param critic_batch_size: samples per critic step (None: the whole rollout for "kfac", 512 for "adam")
    :param critic_kfac_kwargs: keyword arguments of the critic's :class:`~sb3_kfac.KFACOptimizer` (``"kfac"`` only): defaults
        momentum 0.9, dampening 0.9, stat_decay 0.95, damping 0.1, kl_clip 0.3, weight_decay 3e-4, weight_decay_mode "damping",
        inv_update_freq 2, float32_eigh_dim 256, eigh_async False (the ACKTR code's value-function optimizer, its weight decay
        in the damping rather than the loss)
    :param distributed: data-parallel training over torch.distributed (:doc:`/distributed`): False (one process),
        True (the default process group, initialized from torchrun's environment where needed) or a
        :class:`~sb3_kfac.common.distributed.Distributed`; not saved with the model
    :param _init_setup_model: whether to build the network at the creation of the instance
    """

    #: δ 0.01 (the ablation's screen of the update ACKTR shares with PPOKFAC) and kl_clip 0.01, the report's code's
    trust_region: ClassVar[float] = 0.01
    #: MlpPolicy's log_std stepped by its gradient over 0.2, and the critic fitted by Adam (5 epochs of 512 at 3e-3):
    #: ACKTR's rules at 1M steps × 3 seeds on InvertedDoublePendulum, Hopper and Reacher (docs/ablation.md, "ACKTR
    #: against the published ACKTR"); other free parameters by their exact blocks
    own_kfac_defaults: ClassVar[dict[str, Any]] = dict(free_curvature="auto")
    auto_critic_fit: ClassVar[str] = "adam"

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": ActorCriticPolicy,
        "CnnPolicy": ActorCriticCnnPolicy,
        "MultiInputPolicy": MultiInputActorCriticPolicy,
    }

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 0.03,
        n_steps: int = 2048,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float | None = None,
        rms_prop_eps: float = 1e-5,
        use_rms_prop: bool = False,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        normalize_advantage: bool = True,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        vf_fisher_coef: float = 1.0,
        adaptive_lr: bool = True,
        adaptive_lr_kwargs: dict[str, Any] | None = None,
        kfac_kwargs: dict[str, Any] | None = None,
        critic_fit: str = "auto",
        critic_learning_rate: float | None = None,
        n_critic_epochs: int | None = None,
        critic_batch_size: int | None = None,
        critic_kfac_kwargs: dict[str, Any] | None = None,
        distributed: bool | Distributed = False,
        _init_setup_model: bool = True,
    ) -> None:
        if use_rms_prop or rms_prop_eps != 1e-5:
            warnings.warn(
                "ACKTR: use_rms_prop and rms_prop_eps are not used: ACKTR optimizes with KFACOptimizer, configured by "
                "`kfac_kwargs` (and `learning_rate`).",
                stacklevel=2,
            )
        self._init_kfac(
            learning_rate,
            max_grad_norm,
            vf_fisher_coef,
            adaptive_lr,
            adaptive_lr_kwargs,
            kfac_kwargs,
            policy_kwargs,
            critic_fit,
            critic_learning_rate,
            n_critic_epochs,
            critic_batch_size,
            critic_kfac_kwargs,
            distributed,
        )
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,  # type: ignore[arg-type]
            rms_prop_eps=rms_prop_eps,
            use_rms_prop=False,  # SB3 would put RMSprop into policy_kwargs
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=rollout_buffer_class,
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            normalize_advantage=normalize_advantage,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def train(self) -> None:
        """One update: one K-FAC step on A2C's loss over the whole rollout."""
        self._kfac_train(1, None, self._policy_gradient_loss)

    def _policy_gradient_loss(self, batch: Any, distribution: Distribution, values: Tensor) -> tuple[Tensor, dict[str, float]]:
        log_prob = distribution.log_prob(batch_actions(self.action_space, batch.actions))
        advantages = batch.advantages
        if self.normalize_advantage:
            advantages = self.normalized_advantages(advantages)
        policy_loss = -(advantages * log_prob).mean()
        entropy = distribution.entropy()
        entropy_loss = torch.mean(log_prob) if entropy is None else -torch.mean(entropy)
        loss = policy_loss + self.ent_coef * entropy_loss
        if self.joint_vf_coef:
            value_loss = self.value_loss(batch, values)
            loss = loss + self.joint_vf_coef * value_loss
            return loss, {
                "policy_loss": policy_loss.item(),
                "value_loss": value_loss.item(),
                "entropy_loss": entropy_loss.item(),
            }
        return loss, {"policy_loss": policy_loss.item(), "entropy_loss": entropy_loss.item()}

    def learn(
        self: SelfACKTR,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "ACKTR",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfACKTR:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
