"""PPOKFAC: PPO's clipped objective optimized with K-FAC natural gradients (Song & Wu)."""

from __future__ import annotations

import warnings
from typing import Any, ClassVar, TypeVar

import torch
import torch.nn.functional as F
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy, BasePolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from torch import Tensor

from sb3_kfac.common.checks import integer
from sb3_kfac.common.distributed import Distributed
from sb3_kfac.common.kfac_update import KFACAlgorithm, TrainingLoss, batch_actions

SelfPPOKFAC = TypeVar("SelfPPOKFAC", bound="PPOKFAC")


class PPOKFAC(KFACAlgorithm, PPO):
    """PPO's clipped surrogate objective optimized by K-FAC, with the report's KL-adaptive learning rate.

    Every keyword of SB3's :class:`~stable_baselines3.PPO` is accepted with its meaning; the defaults are the
    report's (2048 samples per update, the whole batch per K-FAC step, 2 epochs, η₀ = 0.03) except where the
    ablation chose otherwise (δ = 0.01, the critic fitted apart, ``MlpPolicy``'s ``log_std`` stepped by its gradient
    over a damping of its own, 0.2, GAE's λ 0.97; the report's are :func:`~sb3_kfac.report_settings`, with
    ``log_std`` by its exact Fisher block, as the report describes it; its code steps it by the damping 0.01).
    Each K-FAC step records the true Fisher from actions sampled from the current policy plus the critic's
    Gauss-Newton term (``vf_fisher_coef``), then preconditions the gradient of PPO's loss.

    :param policy: the policy model (MlpPolicy, CnnPolicy, MultiInputPolicy, or an ActorCriticPolicy subclass)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param learning_rate: the initial learning rate η₀, adapted after each update when ``adaptive_lr``;
        with ``adaptive_lr=False``, a constant or a schedule of the remaining progress as in SB3
    :param n_steps: steps per environment per update (the batch is n_steps * n_envs)
    :param batch_size: samples per K-FAC step; None (the default) takes the whole batch, as the report does
    :param n_epochs: passes over the batch per update (≥ 1); one pass is ACKTR
    :param gamma: discount factor
    :param gae_lambda: GAE λ (0.97, the report's code's; SB3's PPO and sb3_kfac before 0.8.0: 0.95)
    :param clip_range: PPO's clipping parameter ε (a constant or a schedule)
    :param clip_range_vf: clipping of the value function's change (None: no clipping), as in SB3's PPO
    :param normalize_advantage: normalize the advantages of each batch
    :param ent_coef: entropy coefficient of the loss
    :param vf_coef: value-function coefficient of the loss (``critic_fit="joint"`` only: a critic fitted apart
        has a loss of its own; another value then gets a warning)
    :param max_grad_norm: clip the gradient to this norm before K-FAC preconditions it; None (the default):
        no clipping: the trust region (``kfac_kwargs['kl_clip']``) scales each step's new direction (with the
        default heavy-ball momentum, ``dampening`` 0, the step itself can reach 1 / (1 − momentum) times that)
    :param use_sde: use generalized State Dependent Exploration (gSDE)
    :param sde_sample_freq: sample a new gSDE noise matrix every n steps (-1: only at the rollout's start)
    :param rollout_buffer_class: rollout buffer class (None: chosen from the observation space)
    :param rollout_buffer_kwargs: keyword arguments of the rollout buffer
    :param target_kl: SB3's early stopping: stop the update's steps once the approximate KL of a batch
        exceeds 1.5 * target_kl (None: off; the adaptive learning rate is the report's control of the KL)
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
        0.9, stat_decay 0.99, damping 1e-2, kl_clip 1e-2, weight_decay 3e-4, inv_update_freq 2,
        max_dense_dim 1024, float32_eigh_dim 256, eigh_async False, dampening 0, free_curvature "auto" (a Gaussian
        policy's state-independent log_std, MlpPolicy's, stepped by its gradient over ``free_damping``, 0.2 where
        None; any other free parameters, such as gSDE's log_std, by their exact Fisher blocks), "exact" (every free
        parameter by its exact block) or "damping" (by its gradient over ``free_damping``), weight_decay_mode
        "gradient", free_damping None (the free parameters' own damping; None: ``damping``, and 0.2 where "auto"
        steps log_std by its damping)
    :param critic_fit: how the critic is fitted: ``"kfac"`` (its own K-FAC optimizer, whole-batch steps, after
        the actor's update, as the report's code fits it), ``"adam"`` (Adam on minibatches, as SB3's PPO fits it,
        in fewer and larger ones, its gradient clipped at norm 0.5 as PPO's default clips it, whatever ``max_grad_norm``),
        ``"joint"`` (its loss in the training loss, its blocks in the actor's K-FAC optimizer and trust region:
        the report's description and sb3_kfac 0.2.0's) or ``"auto"`` (the default: ``"adam"``, or ``"joint"``
        where the critic shares parameters with the actor, as a shared CNN does)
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

    #: δ 0.01 (the report's: 0.002), the ablation's screen and second stage, and kl_clip 0.01, the report's code's
    trust_region: ClassVar[float] = 0.01
    #: MlpPolicy's log_std stepped by its gradient over 0.2, about 10 times as far as its exact block steps it: ahead
    #: of the exact block in the mean AUC over 1M steps × 5 seeds on Reacher, Hopper and HalfCheetah
    #: (docs/ablation.md); other free parameters, which the ablation did not measure, by their exact blocks
    own_kfac_defaults: ClassVar[dict[str, Any]] = dict(free_curvature="auto")
    #: the critic fitted by Adam (5 epochs of 512 at 3e-3): the ablation's ninth round, at 1M steps × 5 seeds ahead of
    #: the critic's own K-FAC in the mean AUC on Reacher and Hopper (docs/ablation.md, "PPOKFAC's default over 0.6.0's")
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
        batch_size: int | None = None,
        n_epochs: int = 2,
        gamma: float = 0.99,
        gae_lambda: float = 0.97,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float | None = None,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        target_kl: float | None = None,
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
        _check_batches(n_epochs, batch_size, normalize_advantage, warn=True)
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
        with warnings.catch_warnings():
            if batch_size is None:  # SB3's warning on a mini-batch that does not divide the rollout is moot
                warnings.filterwarnings("ignore", message="You have specified a mini-batch size", category=UserWarning)
            super().__init__(
                policy,
                env,
                learning_rate=learning_rate,
                n_steps=n_steps,
                # SB3's checks want a mini-batch size > 1: a whole-batch update uses the rollout, whatever is given here
                batch_size=max(n_steps, 2) if batch_size is None else batch_size,
                n_epochs=n_epochs,
                gamma=gamma,
                gae_lambda=gae_lambda,
                clip_range=clip_range,
                clip_range_vf=clip_range_vf,
                normalize_advantage=normalize_advantage,
                ent_coef=ent_coef,
                vf_coef=vf_coef,
                max_grad_norm=max_grad_norm,  # type: ignore[arg-type]
                use_sde=use_sde,
                sde_sample_freq=sde_sample_freq,
                rollout_buffer_class=rollout_buffer_class,
                rollout_buffer_kwargs=rollout_buffer_kwargs,
                target_kl=target_kl,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                policy_kwargs=policy_kwargs,
                verbose=verbose,
                seed=seed,
                device=device,
                _init_setup_model=_init_setup_model,
            )
        self.batch_size = batch_size  # type: ignore[assignment]

    def _setup_model(self) -> None:
        # again here: load() sets the attributes it is given without __init__'s checks (in __init__, the batch size
        # is SB3's stand-in, >= 2)
        _check_batches(self.n_epochs, self.batch_size, self.normalize_advantage, warn=False)
        super()._setup_model()

    def train(self) -> None:
        """One update: ``n_epochs`` K-FAC steps (per batch) on PPO's clipped surrogate."""
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
            self.logger.record("train/clip_range_vf", clip_range_vf)
        self._kfac_train(self.n_epochs, self.batch_size, self._clipped_surrogate(clip_range))
        self.logger.record("train/clip_range", clip_range)

    def value_loss(self, batch: Any, values: Tensor) -> Tensor:
        """PPO's value loss: the squared error to the returns, of values clipped around the rollout's (``clip_range_vf``)."""
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
            values = batch.old_values + torch.clamp(values - batch.old_values, -clip_range_vf, clip_range_vf)
        return F.mse_loss(batch.returns, values)

    def _clipped_surrogate(self, clip_range: float) -> TrainingLoss:
        def loss(batch: Any, distribution: Distribution, values: Tensor) -> tuple[Tensor | None, dict[str, float]]:
            log_prob = distribution.log_prob(batch_actions(self.action_space, batch.actions))
            advantages = batch.advantages
            if self.normalize_advantage and len(advantages) > 1:
                advantages = self.normalized_advantages(advantages)
            ratio = torch.exp(log_prob - batch.old_log_prob)
            policy_loss = -torch.min(
                advantages * ratio, advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
            ).mean()
            entropy = distribution.entropy()
            entropy_loss = torch.mean(log_prob) if entropy is None else -torch.mean(entropy)
            total = policy_loss + self.ent_coef * entropy_loss
            value_metrics = {}
            if self.joint_vf_coef:
                value_loss = self.value_loss(batch, values)
                total = total + self.joint_vf_coef * value_loss
                value_metrics = {"value_loss": value_loss.item()}
            with torch.no_grad():
                log_ratio = log_prob - batch.old_log_prob
                # every rank stops at the same step: the KL of the global batch decides
                approx_kl = self.global_mean(torch.mean((torch.exp(log_ratio) - 1) - log_ratio).item(), len(log_ratio))
            if self.target_kl is not None and approx_kl > 1.5 * self.target_kl:
                if self.verbose >= 1:
                    print(f"Early stopping at update {self._n_updates} due to reaching max kl: {approx_kl:.2f}")
                return None, {"approx_kl": approx_kl}
            return total, {
                "policy_gradient_loss": policy_loss.item(),
                **value_metrics,
                "entropy_loss": entropy_loss.item(),
                "approx_kl": approx_kl,
                "clip_fraction": torch.mean((torch.abs(ratio - 1) > clip_range).float()).item(),
                "loss": total.item(),
            }

        return loss

    def learn(
        self: SelfPPOKFAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PPOKFAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPPOKFAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


def _check_batches(n_epochs: Any, batch_size: Any, normalize_advantage: bool, warn: bool) -> None:
    if not integer(n_epochs) or n_epochs < 1:
        raise ValueError(f"PPOKFAC: invalid n_epochs={n_epochs!r}; allowed: an int >= 1")
    if batch_size is not None and (not integer(batch_size) or batch_size < 1):
        raise ValueError(
            f"PPOKFAC: invalid batch_size={batch_size!r}; allowed: None (the whole batch), an int >= 2, or 1 with "
            "normalize_advantage=False"
        )
    if batch_size == 1:
        # SB3's PPO accepts batches of one sample without advantage normalization: so does PPOKFAC
        if normalize_advantage:
            raise ValueError(
                "PPOKFAC: invalid batch_size=1 with normalize_advantage=True (one advantage normalizes to 0); "
                "allowed: None (the whole batch), an int >= 2, or 1 with normalize_advantage=False"
            )
        if warn:
            warnings.warn(
                "PPOKFAC: batch_size=1 gives every K-FAC step the curvature of one sample; K-FAC is meant for large "
                "batches (the default None takes the whole rollout).",
                stacklevel=3,
            )
