"""The critic fitted apart from the actor: its own optimizer, its own passes over the rollout.

PPOKFAC and ACKTR optimize the actor with K-FAC under a KL trust region. The critic is not part of the
policy's KL, so it can be fitted on its own (``critic_fit``):

* ``"joint"``: the critic's loss is in the training loss and its blocks in the actor's K-FAC optimizer,
  sharing its steps, its learning rate and its trust region (sb3_kfac 0.2.0);
* ``"kfac"``: a second K-FAC optimizer over the critic's parameters alone, with the Gauss-Newton matrix of the
  values (recorded ×4, as the ACKTR code samples it: :func:`~sb3_kfac.common.fisher.critic_fisher_losses`),
  fitting the value targets in whole-batch steps (the ACKTR code's critic, damping 0.1, stat decay 0.95, KL clip
  0.3, the lr·(1−m) momentum convention, but 5 steps per batch by default where it takes 25), after the actor's
  update (also after PPO's ``target_kl`` early stop: the critic is not the policy);
* ``"adam"``: Adam on minibatches, as SB3's PPO and sb3-contrib's TRPO fit their critics, by default in 5 epochs of
  512 at 3e-3 (theirs: 10 epochs of 64 at 3e-4).

The critic's parameters are those that only the value path reaches, found by differentiating both heads
of the policy once, so any :class:`~stable_baselines3.common.policies.ActorCriticPolicy` works as long as
the two heads share no parameter.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance
from torch import Tensor, nn

from sb3_kfac.common.distributed import Distributed
from sb3_kfac.common.fisher import critic_fisher_losses
from sb3_kfac.kfac import KFACOptimizer
from sb3_kfac.kfac.distributed import DataParallel

CRITIC_FITS = ("joint", "kfac", "adam")

# the ACKTR code's value-function K-FAC (old_acktr_cont value_functions.py), in this optimizer's terms, except its
# weight decay: the reference adds an L2 term to the critic's loss ("gradient"); here it enters the damping only, as
# in the ablation's runs (docs/ablation.md). Its 50 plain-SGD cold-start iterations are not reproduced.
CRITIC_KFAC_DEFAULTS: dict[str, Any] = dict(
    momentum=0.9,
    dampening=0.9,
    stat_decay=0.95,
    damping=0.1,
    kl_clip=0.3,
    weight_decay=3e-4,
    weight_decay_mode="damping",
    inv_update_freq=2,
    max_dense_dim=1024,
    float32_eigh_dim=256,
    eigh_async=False,
    free_curvature="exact",
    free_damping=None,
)

# the defaults that depend on the fit: (learning rate, passes over the rollout, batch size; None: the whole rollout).
# K-FAC: 5 steps, not the reference's 25, which cost 0.3-0.5 of PPOSGD's train() where 5 cost 0.05-0.09. Adam: 5 epochs
# of 512 at 3e-3, the ablation's ninth round, where PPOSGD's own fit (10 epochs of 64 at 3e-4) costs 0.44-0.48 of its
# train() and 5 x 512 0.07-0.08; what each learns is in docs/ablation.md
CRITIC_FIT_DEFAULTS: dict[str, tuple[float, int, int | None]] = {"kfac": (0.1, 5, None), "adam": (3e-3, 5, 512)}

# SB3's PPO clips its (joint) gradient at this norm; the Adam critic fits as PPOSGD's critic does
ADAM_MAX_GRAD_NORM = 0.5

# the value loss of one batch: (batch, predicted values) -> loss
ValueLoss = Callable[[Any, Tensor], Tensor]


def split_parameters(policy: ActorCriticPolicy) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
    """The policy's trainable parameters as (actor's, critic's): those the action distribution and the values reach.

    Found by one backward pass of each head on a sampled observation, through SB3's public
    ``get_distribution`` and ``predict_values``, so custom feature extractors and networks are covered.

    :raises ValueError: when a parameter feeds both heads (a shared features extractor with parameters)
    """
    trainable, actor_ids, critic_ids = _reached(policy)
    shared = [name for name, p in policy.named_parameters() if id(p) in actor_ids & critic_ids]
    if shared:
        raise ValueError(
            f"a separate critic fit needs a critic that shares no parameter with the actor; shared: {shared[:4]}"
            f"{' ...' if len(shared) > 4 else ''}. Use critic_fit='joint', or policy_kwargs=dict("
            "share_features_extractor=False)"
        )
    # a parameter neither head reaches (an unused layer) is the actor's: its optimizer skips what gets no gradient
    critic = [p for p in trainable if id(p) in critic_ids]
    return [p for p in trainable if id(p) not in critic_ids], critic


def shared_parameters(policy: ActorCriticPolicy) -> list[str]:
    """The names of the parameters that both heads reach (a shared features extractor's, for example)."""
    _, actor_ids, critic_ids = _reached(policy)
    return [name for name, p in policy.named_parameters() if id(p) in actor_ids & critic_ids]


@contextlib.contextmanager
def action_distribution_kept(policy: ActorCriticPolicy) -> Iterator[None]:
    """Leave the policy's action distribution as it was after a probe of the policy.

    SB3's distributions keep the parameters of their last call: a probe's would hold its graph (or a transform's
    wrapped tensors), which ``copy.deepcopy`` and pickling refuse.

    :param policy: the policy whose ``action_dist`` is restored on leaving the block
    """
    state = dict(vars(policy.action_dist))
    try:
        yield
    finally:
        vars(policy.action_dist).clear()
        vars(policy.action_dist).update(state)


def _reached(policy: ActorCriticPolicy) -> tuple[list[nn.Parameter], set[int], set[int]]:
    """The trainable parameters, and the ids of those the action distribution and the values reach."""
    # a copy's sample: the space's own generator is the one SB3 seeds, and identity-style envs draw their states from it
    obs, _ = policy.obs_to_tensor(copy.deepcopy(policy.observation_space).sample())
    trainable = [p for p in policy.parameters() if p.requires_grad]
    if not trainable:
        return trainable, set(), set()
    training = policy.training
    policy.set_training_mode(False)  # one sample: batch norm must use (and keep) its running statistics
    try:
        with action_distribution_kept(policy):
            actor_grads, critic_grads = _head_gradients(policy, obs, trainable)
    finally:
        policy.set_training_mode(training)
    actor_ids = {id(p) for p, g in zip(trainable, actor_grads) if g is not None}
    critic_ids = {id(p) for p, g in zip(trainable, critic_grads) if g is not None}
    return trainable, actor_ids, critic_ids


def _head_gradients(
    policy: ActorCriticPolicy, obs: Any, trainable: list[nn.Parameter]
) -> tuple[tuple[Tensor | None, ...], tuple[Tensor | None, ...]]:
    """The gradients of a function of the action distribution's parameters, and of the values (None: unreached)."""
    with torch.enable_grad():
        distribution = policy.get_distribution(obs)
        actor_out = distribution.distribution if hasattr(distribution, "distribution") else None
        if isinstance(actor_out, torch.distributions.Categorical):
            head = actor_out.logits.sum()
        elif isinstance(actor_out, torch.distributions.Normal):
            head = actor_out.loc.sum() + actor_out.scale.sum()
        else:  # MultiCategorical, Bernoulli and others: a log-probability reaches every parameter of the head
            # (of the mode, not of a sample, which would draw from torch's seeded generator)
            head = distribution.log_prob(distribution.mode().detach()).sum()
        actor_grads = torch.autograd.grad(head, trainable, allow_unused=True)
        critic_grads = torch.autograd.grad(policy.predict_values(obs).sum(), trainable, allow_unused=True)
    return actor_grads, critic_grads


def make_critic_optimizer(
    policy: ActorCriticPolicy,
    fit: str,
    params: list[nn.Parameter],
    learning_rate: float,
    kfac_kwargs: dict[str, Any],
    data_parallel: DataParallel | None = None,
) -> torch.optim.Optimizer:
    """The critic's own optimizer: K-FAC over the critic's parameters of ``policy`` (its statistics averaged over
    the ranks by ``data_parallel``), or Adam."""
    if fit == "kfac":
        return KFACOptimizer(policy, lr=learning_rate, params=params, distributed=data_parallel, **kfac_kwargs)
    # SB3's PPO uses Adam with eps 1e-5 (its policies' default optimizer_kwargs)
    return torch.optim.Adam(params, lr=float(learning_rate), eps=1e-5)


@dataclass(frozen=True)
class CriticFit:
    """What one fit of the critic did.

    :param value_loss: the mean value loss over the fit's steps
    :param explained_variance: the fitted critic's explained variance on the rollout
    :param steps: the fit's steps
    :param skipped_steps: how many of them were skipped as non-finite
    :param skip_reason: why the last skipped one was (None: none was)
    """

    value_loss: float
    explained_variance: float
    steps: int
    skipped_steps: int
    skip_reason: str | None

    @property
    def stalled(self) -> bool:
        """Every step was skipped: the critic has not changed."""
        return self.skipped_steps == self.steps

    def metrics(self) -> dict[str, float]:
        """What is logged, under ``train/``: SB3's ``value_loss`` and this fit's own figures."""
        return {
            "value_loss": self.value_loss,
            "critic_explained_variance": self.explained_variance,
            "critic_skipped_steps": self.skipped_steps,
        }


def _critic_step(
    policy: ActorCriticPolicy,
    optimizer: torch.optim.Optimizer,
    params: list[nn.Parameter],
    free: list[nn.Parameter],
    batch: Any,
    value_loss: ValueLoss,
    distributed: Distributed | None,
) -> tuple[float, bool]:
    """One step of the critic on ``batch``: its loss, and whether the step was taken (K-FAC checks its own direction;
    Adam's gradient is checked here, as a NaN would enter its moments for good). ``free`` are the K-FAC critic's free
    parameters, whose curvature needs per-sample gradients."""
    if isinstance(optimizer, KFACOptimizer):
        skipped_before = optimizer.skipped_steps
        with optimizer.record_curvature() as curvature:
            values = policy.predict_values(batch.observations).flatten()
            fisher_losses = critic_fisher_losses(values)
            if free:  # a critic's own free parameters (a norm layer's scale) need per-sample gradients
                curvature.backward_per_sample(fisher_losses, retain_graph=True, params=free)
            else:
                curvature.backward(fisher_losses.mean(), retain_graph=True)
    else:
        values = policy.predict_values(batch.observations).flatten()
    loss = value_loss(batch, values)
    optimizer.zero_grad()
    loss.backward()
    if distributed is not None:
        distributed.average_gradients(params, len(batch.returns))
    if isinstance(optimizer, KFACOptimizer):
        optimizer.step()
        return loss.item(), optimizer.skipped_steps == skipped_before
    if not torch.isfinite(torch.nn.utils.clip_grad_norm_(params, ADAM_MAX_GRAD_NORM)):
        return loss.item(), False
    optimizer.step()
    return loss.item(), True


def fit_critic(
    policy: ActorCriticPolicy,
    optimizer: torch.optim.Optimizer,
    rollout_buffer: RolloutBuffer,
    whole: Any,
    n_epochs: int,
    batch_size: int | None,
    value_loss: ValueLoss,
    distributed: Distributed | None = None,
) -> CriticFit:
    """Fit the critic to the rollout's value targets: ``n_epochs`` passes in batches of ``batch_size``.

    K-FAC steps record the critic's Gauss-Newton Fisher on the same forward pass as the loss; the actor's
    parameters, its optimizer and its momentum are not touched.

    :param policy: the actor-critic policy
    :param optimizer: the critic's optimizer (:func:`make_critic_optimizer`)
    :param rollout_buffer: the rollout, for minibatches
    :param whole: the whole rollout as one batch (reused by whole-batch steps, as the actor's update does)
    :param n_epochs: passes over the rollout
    :param batch_size: samples per step (None: the whole rollout)
    :param value_loss: the loss of the values of a batch
    :param distributed: the ranks of data-parallel training, whose gradients are averaged before each step
    :return: what the fit did
    """
    params = [p for group in optimizer.param_groups for p in group["params"]]
    free = [h.params[0] for h in optimizer.registration.free_helpers] if isinstance(optimizer, KFACOptimizer) else []
    losses, taken = [], []
    for _ in range(n_epochs):
        for batch in [whole] if batch_size is None else rollout_buffer.get(batch_size):
            loss, took = _critic_step(policy, optimizer, params, free, batch, value_loss, distributed)
            losses.append(loss)
            taken.append(took)
    # the critic's gradients are spent: none may reach the actor's step (its gradient clipping, say)
    optimizer.zero_grad(set_to_none=True)
    with torch.no_grad():
        fitted = policy.predict_values(whole.observations).flatten()
    skipped = taken.count(False)
    if not skipped:
        reason = None
    elif isinstance(optimizer, KFACOptimizer):
        reason = optimizer.last_skip_reason
    else:
        reason = "Adam's gradient is not finite (non-finite value targets or observations?)"
    return CriticFit(
        float(np.mean(losses)),
        float(explained_variance(fitted.cpu().numpy(), whole.returns.cpu().numpy())),
        len(taken),
        skipped,
        reason,
    )
