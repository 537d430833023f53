"""PPOSGD: SB3's PPO with the settings of the report's first-order baseline."""

from __future__ import annotations

from typing import Any, TypeVar

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import LinearSchedule

from sb3_kfac.common.callbacks import callbacks_first
from sb3_kfac.common.distributed import (
    Distributed,
    GradientAverager,
    SyncVecNormalize,
    prepare_learn,
    rank_seed,
    resolve,
)

SelfPPOSGD = TypeVar("SelfPPOSGD", bound="PPOSGD")


class PPOSGD(PPO):
    """SB3's :class:`~stable_baselines3.PPO`, unchanged, with the report's PPOSGD defaults.

    The PPO paper's MuJoCo settings, which the report uses: 2048 steps per update, 10 epochs of minibatches
    of 64, Adam with a learning rate of 3e-4 decayed linearly to 0 over training, clip range 0.2, γ = 0.99,
    GAE λ = 0.95. Only the defaults differ from PPO; every keyword means what it means there. A float
    ``learning_rate`` is constant, as in SB3: the report's Humanoid run (1e-4, decayed) is
    ``learning_rate=LinearSchedule(1e-4, 0.0, 1.0)``.

    One keyword is PPOSGD's own: ``distributed`` (False, True or a :class:`~sb3_kfac.common.distributed.Distributed`)
    trains on every rank of a torch.distributed process group (:doc:`/distributed`): each minibatch's gradients
    are averaged over the ranks before they are clipped, as DDP does, and each rank normalizes its own minibatch's
    advantages, as SB3's PPO does in one process. ``target_kl`` is not supported there (each rank would stop at
    its own minibatch). Not saved with the model.
    """

    distributed: Distributed | None
    _vec_normalize_sync: SyncVecNormalize | None = None

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = LinearSchedule(3e-4, 0.0, 1.0),  # noqa: B008 (immutable)
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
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
        distributed: bool | Distributed = False,
        _init_setup_model: bool = True,
    ) -> None:
        if not isinstance(distributed, (bool, Distributed)):
            resolve("PPOSGD", distributed)  # names the bad value
        self.distributed = distributed  # type: ignore[assignment]  # resolved in _setup_model, as load() sets it
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            clip_range=clip_range,
            clip_range_vf=clip_range_vf,
            normalize_advantage=normalize_advantage,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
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

    def _setup_model(self) -> None:
        self.distributed = resolve("PPOSGD", getattr(self, "distributed", False))
        if self.distributed is not None and self.target_kl is not None:
            raise ValueError(
                f"PPOSGD: invalid target_kl={self.target_kl!r} with distributed training; allowed: None (each rank would "
                "stop the update at its own minibatch, and the ranks would part)"
            )
        self.seed = rank_seed(self.seed, self.distributed, self.n_envs)
        super()._setup_model()
        if self.distributed is not None:
            self.distributed.broadcast_parameters(self.policy)
            self._gradient_averager = GradientAverager(self.policy.parameters(), self.policy.optimizer, self.distributed)

    def _excluded_save_params(self) -> list[str]:
        # a process group and its hooks are this run's, not the model's: load() takes distributed= again
        return [*super()._excluded_save_params(), "distributed", "_gradient_averager", "_vec_normalize_sync"]

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        ours = [] if self._vec_normalize_sync is None else [self._vec_normalize_sync]
        return super()._init_callback(callbacks_first(ours, callback), progress_bar)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        self._vec_normalize_sync = prepare_learn(self, self.distributed)
        return super()._setup_learn(*args, **kwargs)

    def learn(
        self: SelfPPOSGD,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PPOSGD",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPPOSGD:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
