"""The one K-FAC update that PPOKFAC and ACKTR share, and what both add to SB3's on-policy algorithms.

One update, top to bottom (``KFACAlgorithm._kfac_train``):

1. Keep the policy before the update, π_old, to measure the update's KL at the end.
2. For each epoch and each batch (the whole rollout by default): inside ``record_curvature``, one forward
   pass gives the action distribution and the values; the Fisher loss of actions sampled from the
   *current* policy plus the critic's Gauss-Newton term records the factors (``kfac_step``).
3. The training loss of the algorithm (PPO's clipped surrogate, or A2C's policy gradient) is computed on the
   same forward pass, and its gradient gets one K-FAC trust-region step.
4. Where every step of the last 10 updates was skipped as non-finite, stop with an error that says why.
5. A critic fitted apart (``critic_fit`` "kfac" or "adam"): its own passes over the rollout, its own optimizer
   (:func:`~sb3_kfac.common.critic.fit_critic`), with the same stop for a fit that takes no step.
6. Measure KL(π_old ‖ π_new) over the batch: logged, and read by :class:`KLAdaptiveLR` to adapt η.

ACKTR is this update with one epoch and A2C's loss; with the whole batch and one epoch, PPO's ratio is 1
and its clipped surrogate has A2C's gradient, so ACKTR equals PPOKFAC with ``n_epochs=1`` and the same settings
(their defaults differ: ``free_curvature``, and how ``critic_fit="auto"`` fits a critic of its own).
"""

from __future__ import annotations

import copy
import inspect
import io
import math
import pathlib
import warnings
from collections.abc import Callable, Iterable
from typing import Any, ClassVar, NoReturn

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.distributions import Distribution, kl_divergence, sum_independent_dims
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import load_from_zip_file, save_to_zip_file
from stable_baselines3.common.type_aliases import MaybeCallback, Schedule
from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, explained_variance
from torch import Tensor

from sb3_kfac.common.callbacks import KLAdaptiveLR, VecNormalizeGuard, callbacks_first
from sb3_kfac.common.checks import caller_level, check, check_learning_rate, finite, integer, known_keys
from sb3_kfac.common.critic import (
    CRITIC_FIT_DEFAULTS,
    CRITIC_FITS,
    CRITIC_KFAC_DEFAULTS,
    fit_critic,
    make_critic_optimizer,
    shared_parameters,
    split_parameters,
)
from sb3_kfac.common.distributed import (
    Distributed,
    SyncVecNormalize,
    prepare_learn,
    rank_seed,
    resolve,
)
from sb3_kfac.common.fisher import policy_forward, sampled_fisher_losses
from sb3_kfac.common.free_parameters import check_free_curvature, resolve_free_curvature
from sb3_kfac.common.saving import (
    LEGACY_ADAPTIVE_LR_SETTINGS,
    LEGACY_KFAC_SETTINGS,
    LOAD_OVERRIDES,
    NEWER_SETTINGS,
    OWN_SETTINGS,
    apply_kfac_settings,
    atomic_write,
    check_zip,
    optimizer_setting,
    same_rate,
    saved_settings,
    warn_changed,
)
from sb3_kfac.kfac import KFACOptimizer

# the report's K-FAC settings (old_acktr_cont's policy optimizer: eigenbases every 2 steps, weight decay 3e-4), but
# heavy-ball momentum (dampening 0, where that code's is lr·(1−m)) and log_std by its exact Fisher block: stepped by the
# damping alone, as that code steps it, the policy's std collapses early (docs/ablation.md); PPOKFAC's and ACKTR's own
# defaults (own_kfac_defaults: "auto") step it by a damping of its own
KFAC_DEFAULTS: dict[str, Any] = dict(
    momentum=0.9,
    stat_decay=0.99,
    damping=1e-2,
    kl_clip=1e-2,  # the report's code's; each algorithm's default is its trust_region
    weight_decay=3e-4,
    inv_update_freq=2,
    max_dense_dim=1024,
    float32_eigh_dim=256,
    eigh_async=False,
    dampening=0.0,
    free_curvature="exact",
    weight_decay_mode="gradient",
    free_damping=None,
)


# "auto": a critic fitted apart (each algorithm's auto_critic_fit) where it shares no parameter with the actor, else
# jointly (as ACKTR's Atari code fits its shared trunk)
ALGORITHM_CRITIC_FITS = ("auto", *CRITIC_FITS)


# the methods that define what an SB3 actor-critic policy acts with, which the K-FAC update rebuilds from its modules
DISTRIBUTION_METHODS = ("forward", "evaluate_actions", "get_distribution", "predict_values", "_get_action_dist_from_latent")
# updates in a row whose every K-FAC step was skipped before training stops with an error instead of running on
# unchanged (a NaN reward that poisoned the normalization, an eigendecomposition that always fails)
MAX_SKIPPED_UPDATES = 10

# the training loss of one batch: (batch, distribution, values) -> (loss, metrics to log); a loss of None stops the
# update before this step (PPO's ``target_kl`` early stopping), whose metrics are still logged (its approx_kl, as SB3's)
TrainingLoss = Callable[[Any, Distribution, Tensor], "tuple[Tensor | None, dict[str, float]]"]

# metrics logged as SB3's PPO logs them: approx_kl the mean over the last epoch (the one that stopped, with its
# stopping step), loss the last step's; the others the mean over every step of the update
LAST_EPOCH_METRICS = frozenset({"approx_kl"})
LAST_STEP_METRICS = frozenset({"loss"})


def kfac_step(
    policy: ActorCriticPolicy,
    optimizer: KFACOptimizer,
    batch: Any,
    training_loss: TrainingLoss,
    vf_fisher_coef: float,
    max_grad_norm: float | None = None,
    distributed: Distributed | None = None,
) -> tuple[dict[str, float], bool]:
    """Record the true Fisher on ``batch``, then take one K-FAC step on the training loss's gradient.

    :param policy: the actor-critic policy (its optimizer is ``optimizer``)
    :param optimizer: the K-FAC optimizer of ``policy``
    :param batch: rollout samples with ``observations`` (what ``training_loss`` needs besides)
    :param training_loss: the algorithm's loss on the batch, computed from this step's forward pass
    :param vf_fisher_coef: weight of the critic's Gauss-Newton term in the Fisher loss
    :param max_grad_norm: clip the gradient to this norm before preconditioning (None: no clipping)
    :param distributed: the ranks of data-parallel training, whose gradients are averaged before the clipping
        (the optimizer averages their statistics itself)
    :return: the training loss's metrics, and False when ``training_loss`` stopped the update (no step taken)
    """
    with optimizer.record_curvature() as curvature:
        distribution, values = policy_forward(policy, batch.observations, curvature)
        fisher_losses = sampled_fisher_losses(distribution, values, vf_fisher_coef)
        # free parameters other than log_std (a custom module's) need the vectorized per-sample pass
        viewed = {id(p) for p in curvature.per_sample_params}
        others = [h.params[0] for h in optimizer.registration.free_helpers if id(h.params[0]) not in viewed]
        if others:
            curvature.backward_per_sample(fisher_losses, retain_graph=True, params=others)
        else:
            curvature.backward(fisher_losses.mean(), retain_graph=True)
        # in the block, so that a stopped update (PPO's target_kl) leaves the factors as a step not taken would;
        # paused, so that a loss that runs the policy again adds no rows to them
        with curvature.pause():
            loss, metrics = training_loss(batch, distribution, values)
        if loss is None:
            curvature.discard()
            return metrics, False
    optimizer.zero_grad()
    loss.backward()
    # the optimizer's own parameters: a critic fitted apart has gradients of its own
    params = [p for group in optimizer.param_groups for p in group["params"]]
    if distributed is not None:
        distributed.average_gradients(params, len(batch.returns))
    if max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
    optimizer.step()
    return metrics, True


def mean_kl(old: Distribution, new: Distribution) -> float:
    """Mean over the batch of KL(old ‖ new), summed over independent action dimensions."""
    kl = kl_divergence(old, new)
    if kl.dim() > 1:
        kl = sum_independent_dims(kl)
    return kl.mean().item()


def batch_actions(action_space: spaces.Space, actions: Tensor) -> Tensor:
    """Rollout actions as the distribution's ``log_prob`` takes them (Discrete: a flat long tensor)."""
    return actions.long().flatten() if isinstance(action_space, spaces.Discrete) else actions


class KFACAlgorithm(OnPolicyAlgorithm):
    """What PPOKFAC and ACKTR add to SB3's PPO and A2C: the K-FAC optimizer, its update, the adaptive η.

    Subclasses call :meth:`_init_kfac` before SB3's ``__init__`` (which may build the model) and implement
    ``train()`` as one call of :meth:`_kfac_train` with their loss.
    """

    policy: ActorCriticPolicy
    rollout_buffer: RolloutBuffer
    #: the trust region of an update where the caller sets none: the KL-adaptive rule's target δ and the K-FAC step's
    #: ``kl_clip``, each algorithm's from its ablation (docs/ablation.md); the report's δ is 0.002 (report_settings())
    trust_region: ClassVar[float] = 0.01
    #: the actor's K-FAC settings in which the algorithm's defaults differ from KFAC_DEFAULTS (besides ``kl_clip``)
    own_kfac_defaults: ClassVar[dict[str, Any]] = {}
    #: how ``critic_fit="auto"`` fits a critic that shares no parameter with the actor, from the algorithm's ablation
    auto_critic_fit: ClassVar[str] = "kfac"
    # set by _init_kfac
    vf_fisher_coef: float
    adaptive_lr: bool
    adaptive_lr_kwargs: dict[str, Any]
    kfac_kwargs: dict[str, Any]
    kl_after_update: float | None
    critic_fit: str
    critic_learning_rate: float
    n_critic_epochs: int
    critic_batch_size: int | None
    critic_kfac_kwargs: dict[str, Any]
    critic_optimizer: torch.optim.Optimizer | None
    distributed: Distributed | None
    _vec_normalize_sync: SyncVecNormalize | None = None

    @classmethod
    def kfac_defaults(cls) -> dict[str, Any]:
        """The settings of the actor's K-FAC optimizer that ``kfac_kwargs`` completes."""
        return {**KFAC_DEFAULTS, **cls.own_kfac_defaults, "kl_clip": cls.trust_region}

    @classmethod
    def adaptive_lr_defaults(cls) -> dict[str, Any]:
        """The settings of :class:`~sb3_kfac.KLAdaptiveLR` that ``adaptive_lr_kwargs`` completes."""
        return {"delta": cls.trust_region}

    def _init_kfac(
        self,
        learning_rate: Any,
        max_grad_norm: float | None,
        vf_fisher_coef: float,
        adaptive_lr: bool,
        adaptive_lr_kwargs: dict[str, Any] | None,
        kfac_kwargs: dict[str, Any] | None,
        policy_kwargs: dict[str, Any] | None,
        critic_fit: str = "auto",
        critic_learning_rate: float | None = None,
        n_critic_epochs: int | None = None,
        critic_batch_size: int | None = None,
        critic_kfac_kwargs: dict[str, Any] | None = None,
        distributed: bool | Distributed = False,
    ) -> None:
        algorithm = type(self).__name__
        if not isinstance(distributed, (bool, Distributed)):
            resolve(algorithm, distributed)  # names the bad value
        self._init_critic(algorithm, critic_fit, critic_learning_rate, n_critic_epochs, critic_batch_size, critic_kfac_kwargs)
        initial = check_learning_rate(algorithm, learning_rate)
        # rl-zoo3 wraps a float learning rate in ConstantSchedule: that is not a schedule to warn about
        if callable(learning_rate) and not isinstance(learning_rate, ConstantSchedule) and adaptive_lr:
            warnings.warn(
                f"{algorithm}: learning_rate is a schedule but adaptive_lr=True: only its initial value is used, as "
                "the initial learning rate that KLAdaptiveLR adapts. Pass adaptive_lr=False to follow the schedule.",
                stacklevel=3,
            )
        check(algorithm, "max_grad_norm", max_grad_norm, max_grad_norm is None or max_grad_norm > 0, "None or > 0")
        check(
            algorithm, "vf_fisher_coef", vf_fisher_coef, finite(vf_fisher_coef) and vf_fisher_coef >= 0, "a finite float >= 0"
        )
        kfac_kwargs = known_keys(algorithm, "kfac_kwargs", kfac_kwargs, KFAC_DEFAULTS, "`learning_rate`")
        kfac_kwargs = {**self.kfac_defaults(), **kfac_kwargs}
        check_free_curvature(algorithm, kfac_kwargs["free_curvature"])
        for name, kwargs in (("kfac_kwargs", kfac_kwargs), ("critic_kfac_kwargs", self.critic_kfac_kwargs)):
            damping, weight_decay = ({**KFAC_DEFAULTS, **kwargs}[k] for k in ("damping", "weight_decay"))
            # a damping of 0 leaves (A ⊗ G)⁻¹ undefined wherever a factor is singular, and every such step is skipped;
            # other bad values are the optimizer's to name
            if damping == 0 and weight_decay == 0:
                check(algorithm, f"{name} damping", damping, False, "> 0 (or weight_decay > 0) in the algorithms")
        allowed_adaptive = set(inspect.signature(KLAdaptiveLR.__init__).parameters) - {"self", "verbose"}
        adaptive_lr_kwargs = {
            **self.adaptive_lr_defaults(),
            **known_keys(algorithm, "adaptive_lr_kwargs", adaptive_lr_kwargs, allowed_adaptive),
        }
        adaptive = KLAdaptiveLR(**adaptive_lr_kwargs)  # validates the values and names the wrong one
        if adaptive_lr and not adaptive.min_lr <= initial <= adaptive.max_lr:
            warnings.warn(
                f"{algorithm}: learning_rate={initial} is outside the KL rule's [min_lr, max_lr] = [{adaptive.min_lr}, "
                f"{adaptive.max_lr}] (adaptive_lr_kwargs): the first adaptation brings it inside.",
                stacklevel=3,
            )
        for key in ("optimizer_class", "optimizer_kwargs"):
            if policy_kwargs and key in policy_kwargs:
                warnings.warn(
                    f"{algorithm}: policy_kwargs['{key}'] is not used: {algorithm} optimizes with KFACOptimizer, "
                    "configured by `kfac_kwargs` (and `learning_rate`).",
                    stacklevel=3,
                )
        self.vf_fisher_coef = vf_fisher_coef
        self.adaptive_lr = adaptive_lr
        self.adaptive_lr_kwargs = adaptive_lr_kwargs
        self.kfac_kwargs = kfac_kwargs
        self.kl_after_update = None
        self.skipped_updates = 0  # updates in a row that took no step
        self.critic_skipped_updates = 0  # updates in a row whose critic fit (apart from the actor) took no step
        self.distributed = distributed  # type: ignore[assignment]  # resolved in _setup_model, as load() sets it

    def _init_critic(
        self,
        algorithm: str,
        critic_fit: str,
        critic_learning_rate: float | None,
        n_critic_epochs: int | None,
        critic_batch_size: int | None,
        critic_kfac_kwargs: dict[str, Any] | None,
    ) -> None:
        check(algorithm, "critic_fit", critic_fit, critic_fit in ALGORITHM_CRITIC_FITS, f"one of {ALGORITHM_CRITIC_FITS}")
        if critic_fit == "joint":
            for name, value in [
                ("critic_learning_rate", critic_learning_rate),
                ("n_critic_epochs", n_critic_epochs),
                ("critic_batch_size", critic_batch_size),
                ("critic_kfac_kwargs", critic_kfac_kwargs),
            ]:
                check(algorithm, name, value, value is None, "None with critic_fit='joint' (set critic_fit='kfac' or 'adam')")
        kfac_fits = ("kfac", "auto") if self.auto_critic_fit == "kfac" else ("kfac",)
        if critic_fit not in kfac_fits:
            fits = " or ".join(repr(f) for f in kfac_fits)
            check(
                algorithm,
                "critic_kfac_kwargs",
                critic_kfac_kwargs,
                critic_kfac_kwargs is None,
                f"None unless critic_fit={fits}",
            )
        self.critic_fit = critic_fit
        self.critic_learning_rate = critic_learning_rate  # type: ignore[assignment]
        self.n_critic_epochs = n_critic_epochs  # type: ignore[assignment]
        self.critic_batch_size = critic_batch_size
        kwargs = known_keys(
            algorithm, "critic_kfac_kwargs", critic_kfac_kwargs, CRITIC_KFAC_DEFAULTS, "`critic_learning_rate`"
        )
        self.critic_kfac_kwargs = {**CRITIC_KFAC_DEFAULTS, **kwargs}
        check_free_curvature(algorithm, self.critic_kfac_kwargs["free_curvature"], "critic_kfac_kwargs")
        self.critic_optimizer = None
        self._resolve_critic(algorithm)

    def _resolve_critic(self, algorithm: str) -> None:
        """The critic's settings left at None get the fit's defaults; all are checked (again after load())."""
        if self.critic_fit in ("joint", "auto"):  # "auto" is resolved once the policy exists (_setup_model)
            return
        default_lr, default_epochs, default_batch = CRITIC_FIT_DEFAULTS[self.critic_fit]
        if self.critic_learning_rate is None:
            self.critic_learning_rate = default_lr
        if self.n_critic_epochs is None:
            self.n_critic_epochs = default_epochs
        if self.critic_batch_size is None:
            self.critic_batch_size = default_batch
        lr, epochs, batch = self.critic_learning_rate, self.n_critic_epochs, self.critic_batch_size
        ok_lr = finite(lr) and lr > 0
        check(algorithm, "critic_learning_rate", lr, ok_lr, "a finite float > 0 (None: the fit's default)")
        ok_epochs = integer(epochs) and epochs >= 1
        check(algorithm, "n_critic_epochs", epochs, ok_epochs, "an int >= 1 (None: the fit's default)")
        ok_batch = batch is None or (integer(batch) and batch >= 2)
        check(algorithm, "critic_batch_size", batch, ok_batch, "an int >= 2 (None: the fit's default)")

    def _setup_model(self) -> None:
        algorithm = type(self).__name__
        # before SB3 builds it with actor-critic keywords, which another policy class fails on with a TypeError
        policy_class = self.policy_class
        if not (isinstance(policy_class, type) and issubclass(policy_class, ActorCriticPolicy)):
            name = getattr(policy_class, "__name__", repr(policy_class))
            raise ValueError(
                f"{algorithm}: invalid policy={name}; allowed: an SB3 ActorCriticPolicy (MlpPolicy, CnnPolicy, "
                "MultiInputPolicy or a subclass)"
            )
        overridden = [
            name for name in DISTRIBUTION_METHODS if getattr(policy_class, name) is not getattr(ActorCriticPolicy, name)
        ]
        if overridden:
            raise ValueError(
                f"{algorithm}: invalid policy={policy_class.__name__}: it overrides {', '.join(overridden)}. K-FAC's update "
                "builds the action distribution and the values from the policy's modules (extract_features, "
                "mlp_extractor, action_net, log_std, value_net) in one pass that records their curvature, so it would "
                "train another policy than the one that acts; allowed: a subclass that changes those modules "
                "(features_extractor_class, net_arch, activation_fn), not these methods"
            )
        ent_coef, vf_coef = self.ent_coef, self.vf_coef  # type: ignore[attr-defined]
        check(algorithm, "ent_coef", ent_coef, finite(ent_coef), "a finite float")
        check(algorithm, "vf_coef", vf_coef, finite(vf_coef) and vf_coef >= 0, "a finite float >= 0")
        self.distributed = resolve(algorithm, getattr(self, "distributed", False))
        self.seed = rank_seed(self.seed, self.distributed, self.n_envs)
        world_size = 1 if self.distributed is None else self.distributed.world_size
        if self.normalize_advantage and self.n_steps * self.n_envs * world_size == 1:  # type: ignore[attr-defined]
            raise ValueError(  # one advantage standardizes to NaN: every step would be skipped
                f"{algorithm}: invalid n_steps=1 with one environment and normalize_advantage=True; allowed: "
                "n_steps * n_envs > 1, or normalize_advantage=False"
            )
        super()._setup_model()
        if self.distributed is not None:
            self.distributed.broadcast_parameters(self.policy)
        # SB3 builds the policy's optimizer from its parameters only; K-FAC needs the modules, so it replaces it
        try:
            if self.critic_fit == "auto":
                self._choose_critic_fit(algorithm)
            if self.critic_fit == "joint":
                self.kfac_kwargs = resolve_free_curvature(self.policy, self.kfac_kwargs)
                self.policy.optimizer = KFACOptimizer(
                    self.policy, lr=self.lr_schedule(1.0), distributed=self._data_parallel(), **self.kfac_kwargs
                )
                return
            self._resolve_critic(algorithm)
            ignored = [f"{name}={value}" for name, value, default in self._joint_only_settings() if value != default]
            if ignored:
                warnings.warn(
                    f"{algorithm}: {', '.join(ignored)} is not used: the critic is fitted apart (critic_fit="
                    f"{self.critic_fit!r}), with its own loss and optimizer; they weigh the critic in the joint fit only "
                    "(critic_fit='joint')",
                    stacklevel=caller_level(),
                )
            actor, critic = split_parameters(self.policy)
            self.kfac_kwargs = resolve_free_curvature(self.policy, self.kfac_kwargs, actor)
            self.policy.optimizer = KFACOptimizer(
                self.policy, lr=self.lr_schedule(1.0), params=actor, distributed=self._data_parallel(), **self.kfac_kwargs
            )
            self.critic_optimizer = make_critic_optimizer(
                self.policy,
                self.critic_fit,
                critic,
                self.critic_learning_rate,
                self.critic_kfac_kwargs,
                self._data_parallel() if self.critic_fit == "kfac" else None,
            )
        except ValueError as error:
            raise ValueError(f"{algorithm}: {error}") from error

    def _data_parallel(self) -> Any:
        """The K-FAC optimizers' collectives (None in one process)."""
        return None if self.distributed is None else self.distributed.data_parallel()

    def normalized_advantages(self, advantages: Tensor) -> Tensor:
        """The advantages standardized over the batch: every rank's batch in data-parallel training."""
        if self.distributed is not None:
            return self.distributed.normalize(advantages)
        return (advantages - advantages.mean()) / (advantages.std() + 1e-8)

    def global_mean(self, value: float, samples: int) -> float:
        """``value``, a mean over this rank's ``samples``, as the mean over every rank's (itself in one process)."""
        return value if self.distributed is None else self.distributed.mean(value, samples)

    def _joint_only_settings(self) -> list[tuple[str, float, float]]:
        """(name, value, default) of the settings that weigh the critic in the joint fit only."""
        return [(name, getattr(self, name), self._constructor_default(name)) for name in ("vf_coef", "vf_fisher_coef")]

    def _constructor_default(self, name: str) -> Any:
        """The default of a constructor argument, from the first class up the MRO whose ``__init__`` names it (a
        user's subclass may take ``**kwargs``)."""
        for cls in type(self).__mro__:
            if "__init__" in vars(cls):
                parameter = inspect.signature(vars(cls)["__init__"]).parameters.get(name)
                if parameter is not None and parameter.default is not inspect.Parameter.empty:
                    return parameter.default
        raise KeyError(name)

    def _choose_critic_fit(self, algorithm: str) -> None:
        """critic_fit="auto": the algorithm's ``auto_critic_fit`` where the critic shares no parameter with the actor,
        else "joint"."""
        if not any(p.requires_grad for p in self.policy.parameters()):
            self.critic_fit = "joint"  # nothing to split: the optimizer's own error says what is wrong
            return
        shared = shared_parameters(self.policy)
        if not shared:
            self.critic_fit = self.auto_critic_fit
            self._resolve_critic(algorithm)
            return
        given = [
            name
            for name, value in [
                ("critic_learning_rate", self.critic_learning_rate),
                ("n_critic_epochs", self.n_critic_epochs),
                ("critic_batch_size", self.critic_batch_size),
            ]
            if value is not None
        ]
        if self.critic_kfac_kwargs != CRITIC_KFAC_DEFAULTS:
            given.append("critic_kfac_kwargs")
        if given:
            raise ValueError(
                f"critic_fit='auto' fits this policy's critic jointly with the actor, since the two share parameters "
                f"({shared[:3]}{' ...' if len(shared) > 3 else ''}), so {', '.join(given)} would not be used; pass "
                "policy_kwargs=dict(share_features_extractor=False) to fit the critic apart, or critic_fit='joint' "
                "without them"
            )
        self.critic_fit = "joint"

    @classmethod
    def load(  # type: ignore[override]
        cls,
        path: str | pathlib.Path | io.BufferedIOBase,
        env: Any = None,
        device: torch.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """SB3's ``load``; the K-FAC settings given here take effect in the loaded optimizers.

        ``learning_rate``, ``kfac_kwargs``, ``critic_kfac_kwargs``, ``adaptive_lr_kwargs`` and ``critic_learning_rate``,
        given as keywords (as rl-zoo3's ``-i`` passes them) or in ``custom_objects``, are merged into the saved ones,
        written into the optimizers, and are what the model then reports and saves. Without them, or with the saved
        values, the saved state is resumed as it was, the adapted learning rate included.
        """
        check_zip(cls.__name__, path)
        legacy = "critic_fit" not in saved_settings(path)  # saved by sb3_kfac 0.2.0
        if legacy and "critic_fit" not in kwargs:
            kwargs["critic_fit"] = "joint"  # its critic is in the actor's optimizer
        # in custom_objects as in keywords (the keywords win, as in SB3): SB3 would set the attribute and leave the
        # restored optimizers running the saved settings
        custom_objects = dict(custom_objects or {})
        given = {key: custom_objects.pop(key) for key in LOAD_OVERRIDES if key in custom_objects}
        told = {key: kwargs.pop(key) for key in LOAD_OVERRIDES if key in kwargs}
        given.update(told)
        with warnings.catch_warnings():
            # a saved value that cannot be unpickled here is replaced by the one given, as SB3's custom_objects does
            for key in given:
                warnings.filterwarnings("ignore", message=f"Could not deserialize object {key}\\.")
            model = super().load(
                path,
                env=env,
                device=device,
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        if legacy:  # the settings 0.2.0 had and did not save, so that the model reports (and saves) what it runs
            model.kfac_kwargs = {**LEGACY_KFAC_SETTINGS, **model.kfac_kwargs}
            model.adaptive_lr_kwargs = {**LEGACY_ADAPTIVE_LR_SETTINGS, **model.adaptive_lr_kwargs}
        # saved before these settings existed: the optimizers run with what their state restored or the constructor's
        # default, and the settings say so
        optimizers = {"kfac_kwargs": model.kfac_optimizer, "critic_kfac_kwargs": model.critic_optimizer}
        for name, optimizer in optimizers.items():
            saved = getattr(model, name, None)
            if isinstance(optimizer, KFACOptimizer) and isinstance(saved, dict):
                missing = {key: optimizer_setting(optimizer, key) for key in NEWER_SETTINGS if key not in saved}
                setattr(model, name, {**saved, **missing})
        model._apply_loaded_settings(given, quiet="learning_rate" not in told)
        return model

    def _apply_loaded_settings(self, given: dict[str, Any], quiet: bool = False) -> None:
        """Write the settings given to ``load`` into the model and its optimizers.

        :param quiet: say nothing of a replaced learning rate (given in ``custom_objects`` alone, as rl-zoo3's enjoy
            gives 0 to every model it loads)
        """
        algorithm = type(self).__name__
        # the saved initial rate given again (rl-zoo3's -i passes the whole entry): the adapted one is resumed
        if "learning_rate" in given and not same_rate(given["learning_rate"], self.learning_rate):
            initial = check_learning_rate(algorithm, given["learning_rate"], frozen=True)
            if not quiet:
                saved, new = {"learning_rate": self.learning_rate}, {"learning_rate": given["learning_rate"]}
                warn_changed(algorithm, "settings", saved, new)
            self.learning_rate = given["learning_rate"]
            self._setup_lr_schedule()
            for group in self.policy.optimizer.param_groups:
                group["lr"] = initial
        if "critic_learning_rate" in given:
            # the saved critic optimizer's state, restored after SB3 built it with the given rate, holds the saved one
            rate = given["critic_learning_rate"]
            if self.critic_optimizer is None:
                check(algorithm, "critic_learning_rate", rate, rate is None, "None with critic_fit='joint'")
            else:
                saved = {"critic_learning_rate": self.critic_learning_rate}
                self.critic_learning_rate = rate
                self._resolve_critic(algorithm)  # None: the fit's default; checked as by the constructor
                warn_changed(algorithm, "settings", saved, {"critic_learning_rate": self.critic_learning_rate})
                for group in self.critic_optimizer.param_groups:
                    group["lr"] = float(self.critic_learning_rate)
        if "adaptive_lr_kwargs" in given:
            allowed = set(inspect.signature(KLAdaptiveLR.__init__).parameters) - {"self", "verbose"}
            changes = known_keys(algorithm, "adaptive_lr_kwargs", given["adaptive_lr_kwargs"], allowed)
            merged = {**self.adaptive_lr_kwargs, **changes}
            KLAdaptiveLR(**merged)
            warn_changed(algorithm, "adaptive_lr_kwargs", self.adaptive_lr_kwargs, changes)
            self.adaptive_lr_kwargs = merged
        if "kfac_kwargs" in given:
            changes = known_keys(algorithm, "kfac_kwargs", given["kfac_kwargs"], KFAC_DEFAULTS, "`learning_rate`")
            changes = self._free_curvature_changes(algorithm, changes)
            warn_changed(algorithm, "kfac_kwargs", self.kfac_kwargs, changes)
            self.kfac_kwargs = apply_kfac_settings(algorithm, "kfac_kwargs", self.kfac_optimizer, self.kfac_kwargs, changes)
        if "critic_kfac_kwargs" in given:
            changes = known_keys(algorithm, "critic_kfac_kwargs", given["critic_kfac_kwargs"], CRITIC_KFAC_DEFAULTS)
            if "free_curvature" in changes:
                check_free_curvature(algorithm, changes["free_curvature"], "critic_kfac_kwargs")
            critic = self.critic_optimizer
            if not isinstance(critic, KFACOptimizer):
                check(algorithm, "critic_kfac_kwargs", changes, False, "None unless the model's critic_fit is 'kfac'")
            else:
                warn_changed(algorithm, "critic_kfac_kwargs", self.critic_kfac_kwargs, changes)
                self.critic_kfac_kwargs = apply_kfac_settings(
                    algorithm, "critic_kfac_kwargs", critic, self.critic_kfac_kwargs, changes
                )

    def _free_curvature_changes(self, algorithm: str, changes: dict[str, Any]) -> dict[str, Any]:
        """``free_curvature`` given to ``load`` as to the constructor: without ``free_damping``, a curvature other than
        the saved one has its blocks damped by ``damping`` (``free_damping`` None); ``"auto"`` resolved for the policy."""
        if "free_curvature" not in changes:
            return changes
        curvature = changes["free_curvature"]
        check_free_curvature(algorithm, curvature)
        if "free_damping" not in changes and curvature != self.kfac_kwargs["free_curvature"]:
            changes = {**changes, "free_damping": None}
        if curvature == "auto":  # over the parameters the loaded actor's optimizer owns
            owned = [param for group in self.kfac_optimizer.param_groups for param in group["params"]]
            resolved = resolve_free_curvature(self.policy, {**self.kfac_kwargs, **changes}, owned)
            changes = {**changes, **{key: resolved[key] for key in ("free_curvature", "free_damping")}}
        return changes

    def set_parameters(self, load_path_or_dict: Any, exact_match: bool = True, device: torch.device | str = "auto") -> None:
        if not isinstance(load_path_or_dict, dict):  # a zip: its parameters, checked before any is written
            _, load_path_or_dict, _ = load_from_zip_file(load_path_or_dict, load_data=False, device=device)
        saved_optimizer = load_path_or_dict.get("policy.optimizer")
        if saved_optimizer is not None and "kfac" not in saved_optimizer:  # SB3 would load the policy, then fail here
            raise ValueError(
                f"{type(self).__name__}: the saved policy.optimizer is not a KFACOptimizer's (a model of SB3's PPO or "
                "A2C, or of PPOSGD?); nothing was loaded. To start from its weights alone: "
                "model.set_parameters({'policy': params['policy']}, exact_match=False), with params from "
                "stable_baselines3.common.save_util.load_from_zip_file"
            )
        if exact_match and "policy" in load_path_or_dict:
            saved = load_path_or_dict.get("critic_optimizer")
            saved_fit = "joint" if saved is None else "kfac" if "kfac" in saved else "adam"
            if saved_fit != self.critic_fit:
                raise ValueError(
                    f"{type(self).__name__}: the saved model's critic was fitted with critic_fit={saved_fit!r}, this "
                    f"model's with {self.critic_fit!r}; load it with the critic_fit it was saved with (a model of "
                    "sb3_kfac 0.2.0: critic_fit='joint', or **report_settings())"
                )
        super().set_parameters(load_path_or_dict, exact_match=exact_match, device=device)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        return ([*state_dicts, "critic_optimizer"] if self.critic_optimizer is not None else state_dicts), tensors

    def _excluded_save_params(self) -> list[str]:
        # a process group is this run's, not the model's: load() takes distributed= again
        return [*super()._excluded_save_params(), "critic_optimizer", "distributed", "_vec_normalize_sync"]

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``, written beside the target and renamed into place: an interrupted save (a kill, a full
        disk) leaves the previous file as it was, never a truncated zip."""
        atomic_write(path, lambda target: super(KFACAlgorithm, self).save(target, exclude=exclude, include=include))

    def save_sb3(self, path: str | pathlib.Path | io.BufferedIOBase, learning_rate: float | Schedule = 3e-4) -> None:
        """Save the model as a zip that plain SB3 opens: ``PPO.load`` (PPOKFAC) or ``A2C.load`` (ACKTR).

        For sharing a trained policy with someone who has SB3 without sb3_kfac: the zip holds the policy and
        the settings SB3's algorithm knows, with a fresh Adam state as SB3 builds it; the K-FAC state, the
        separate critic's optimizer and sb3_kfac's own settings stay out. To resume training with K-FAC, save
        with :meth:`save` instead.

        :param path: where to write the zip (as :meth:`save`)
        :param learning_rate: the learning rate the exported model trains with under SB3 (its Adam's: K-FAC's η,
            adapted by the KL rule, means something else); a float or a schedule, as SB3 takes it
        """
        data = self.__dict__.copy()
        for name in {*self._excluded_save_params(), "policy", *OWN_SETTINGS}:
            data.pop(name, None)
        if data.get("batch_size", 0) is None:  # PPOKFAC's whole batch; SB3's PPO wants a size
            data["batch_size"] = self.n_steps * self.n_envs  # type: ignore[attr-defined]
        if data.get("max_grad_norm", 0) is None:  # no clipping, in the number SB3's clip wants
            data["max_grad_norm"] = math.inf
        data["learning_rate"] = learning_rate
        data["lr_schedule"] = FloatSchedule(learning_rate)
        policy = self.policy
        adam = policy.optimizer_class(  # type: ignore[call-arg]
            policy.parameters(), lr=data["lr_schedule"](1.0), **policy.optimizer_kwargs
        )
        params = {"policy": policy.state_dict(), "policy.optimizer": adam.state_dict()}
        atomic_write(path, lambda target: save_to_zip_file(target, data=data, params=params))

    @property
    def joint_vf_coef(self) -> float:
        """The value loss's coefficient in the training loss: ``vf_coef`` when the critic is fitted jointly, else 0."""
        return self.vf_coef if self.critic_fit == "joint" else 0.0  # type: ignore[attr-defined]

    def value_loss(self, batch: Any, values: Tensor) -> Tensor:
        """The critic's loss on a batch: the mean squared error to the value targets (the returns)."""
        return F.mse_loss(batch.returns, values)

    def _update_learning_rate(self, optimizers: torch.optim.Optimizer | list[torch.optim.Optimizer]) -> None:
        if not self.adaptive_lr:
            super()._update_learning_rate(optimizers)
            return
        # the adapted η lives in the optimizer (saved with it): the schedule must not overwrite it
        self.logger.record("train/learning_rate", self.policy.optimizer.param_groups[0]["lr"])

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        ours: list[BaseCallback] = []
        # first, so that no later callback (a checkpoint) sees poisoned statistics
        if self.get_vec_normalize_env() is not None and not _contains(callback, VecNormalizeGuard):
            ours.append(VecNormalizeGuard())
        # after the guard, which puts back a rank's own poisoned statistics before they are merged
        if self._vec_normalize_sync is not None:
            ours.append(self._vec_normalize_sync)
        if self.adaptive_lr and not _contains(callback, KLAdaptiveLR):
            ours.append(KLAdaptiveLR(**self.adaptive_lr_kwargs))
        return super()._init_callback(callbacks_first(ours, callback), progress_bar)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        self._vec_normalize_sync = prepare_learn(self, self.distributed)
        return super()._setup_learn(*args, **kwargs)

    @property
    def kfac_optimizer(self) -> KFACOptimizer:
        return self.policy.optimizer  # type: ignore[return-value]

    def _kfac_train(self, n_epochs: int, batch_size: int | None, training_loss: TrainingLoss) -> None:
        """The update: ``n_epochs`` passes over the rollout in batches of ``batch_size`` (None: whole)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        optimizer = self.kfac_optimizer
        skipped_before = optimizer.skipped_steps
        whole = next(self.rollout_buffer.get(batch_size=None))
        with torch.no_grad():
            # SB3 policies reuse one Distribution object: the copy keeps the old distribution's tensors
            old_distribution = copy.copy(self.policy.get_distribution(whole.observations))

        # a critic fitted apart is not in the actor's optimizer: its Gauss-Newton term would record nothing
        vf_fisher_coef = self.vf_fisher_coef if self.critic_fit == "joint" else 0.0
        metrics: dict[str, list[float]] = {}
        stepped = 0
        stop = False
        for _ in range(n_epochs):
            for key in LAST_EPOCH_METRICS:
                metrics.pop(key, None)
            # a whole-batch update reuses the batch: its sample order (and so the random numbers each sample
            # gets in the Fisher loss) is the same in every epoch and in ACKTR
            batches = [whole] if batch_size is None else self.rollout_buffer.get(batch_size)
            for batch in batches:
                step_metrics, took = kfac_step(
                    self.policy, optimizer, batch, training_loss, vf_fisher_coef, self.max_grad_norm, self.distributed
                )
                for key, value in step_metrics.items():
                    metrics.setdefault(key, []).append(value)
                if not took:
                    stop = True
                    break
                stepped += 1
            self._n_updates += 1
            if stop:
                break
        took_a_step = optimizer.skipped_steps - skipped_before < stepped
        self.skipped_updates = 0 if took_a_step or not stepped else self.skipped_updates + 1
        if self.skipped_updates >= MAX_SKIPPED_UPDATES:
            reason = f"every K-FAC step of the last {self.skipped_updates} updates was skipped ({optimizer.last_skip_reason})"
            self._stop_stalled(reason, "the parameters")

        if self.critic_optimizer is not None:
            fit = fit_critic(
                self.policy,
                self.critic_optimizer,
                self.rollout_buffer,
                whole,
                self.n_critic_epochs,
                self.critic_batch_size,
                self.value_loss,
                self.distributed,
            )
            for key, value in fit.metrics().items():
                self.logger.record(f"train/{key}", value)
            self.critic_skipped_updates = self.critic_skipped_updates + 1 if fit.stalled else 0
            if self.critic_skipped_updates >= MAX_SKIPPED_UPDATES:
                reason = (
                    f"every step of the critic's fit in the last {self.critic_skipped_updates} updates was skipped "
                    f"({fit.skip_reason})"
                )
                self._stop_stalled(reason, "the critic's parameters")
        with torch.no_grad():
            new_distribution = self.policy.get_distribution(whole.observations)
            kl = self.global_mean(mean_kl(old_distribution, new_distribution), len(whole.returns)) if took_a_step else None
            self.kl_after_update = kl
        for key, values in metrics.items():
            self.logger.record(f"train/{key}", float(values[-1] if key in LAST_STEP_METRICS else np.mean(values)))
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", torch.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/kl", math.nan if self.kl_after_update is None else self.kl_after_update)
        self.logger.record("train/trust_scale", optimizer.last_trust_scale if took_a_step else math.nan)
        self.logger.record("train/skipped_steps", optimizer.skipped_steps)
        self.logger.record("train/eigh_failures", optimizer.eigh_failures)
        self.logger.record("train/rejected_statistics", optimizer.rejected_statistics)

    def _stop_stalled(self, reason: str, unchanged: str) -> NoReturn:
        """Stop training that takes no step: it would run on with nothing changing.

        :param reason: what was skipped, and why
        :param unchanged: what has not changed since, "the parameters" or "the critic's parameters"
        """
        raise RuntimeError(
            f"{type(self).__name__}: {reason}: {unchanged} have not changed since. Training stops instead of running on "
            "unchanged; look for NaN or inf in the rewards and observations (and in VecNormalize's statistics), or for "
            "settings that make every step non-finite."
        )


def _contains(callback: object, kind: type[BaseCallback]) -> bool:
    if isinstance(callback, kind):
        return True
    if isinstance(callback, CallbackList):
        return _contains(callback.callbacks, kind)
    return isinstance(callback, list) and any(_contains(c, kind) for c in callback)
