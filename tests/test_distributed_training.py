"""Data-parallel PPOKFAC, ACKTR and PPOSGD (sb3_kfac.common.distributed): 2 ranks on gloo, spawned by the tests.

The oracle of the update: 2 ranks × 256 samples must take the update that 1 process takes on the union of their
samples (a 2-environment buffer whose columns are the ranks' rollouts), parameters, K-FAC factors and KL alike.
The Fisher losses sample random targets; here they are drawn from a deterministic function of each sample, so
that both sides see the same targets for the same sample whatever their random streams.
"""

from __future__ import annotations

import datetime
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import torch.distributed as dist
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

import sb3_kfac.common.critic as critic_module
import sb3_kfac.common.kfac_update as update_module
from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, KLAdaptiveLR
from sb3_kfac.common.distributed import Distributed
from tests._processes import rank_context

N_STEPS = 256
BUFFER_FIELDS = ("observations", "actions", "rewards", "returns", "episode_starts", "values", "log_probs", "advantages")


def _deterministic_fisher_losses(distribution: Any, values: torch.Tensor, vf_fisher_coef: float) -> torch.Tensor:
    mean, std = distribution.distribution.mean.detach(), distribution.distribution.stddev.detach()
    actions = mean + std * 1.7 * torch.sin(1000.0 * mean)
    return -distribution.log_prob(actions) + vf_fisher_coef * _deterministic_critic_losses(values)


def _deterministic_critic_losses(values: torch.Tensor) -> torch.Tensor:
    noisy = values.detach() + 1.7 * torch.sin(1000.0 * values.detach())
    return (values - noisy).pow(2)


def _patch_fisher_noise() -> None:
    update_module.sampled_fisher_losses = _deterministic_fisher_losses  # type: ignore[assignment]
    critic_module.critic_fisher_losses = _deterministic_critic_losses  # type: ignore[assignment]


class RecordObservations(VecEnvWrapper):
    """The raw observations that the VecNormalize above sees, for an independent computation of its statistics."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self.seen: list[np.ndarray] = []

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.seen.append(obs.copy())
        return obs

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.seen.append(obs.copy())
        return obs, rewards, dones, infos


ALGORITHMS = {
    "ppokfac": lambda env, **kw: PPOKFAC("MlpPolicy", env, n_steps=N_STEPS, **kw),
    "acktr": lambda env, **kw: ACKTR("MlpPolicy", env, n_steps=N_STEPS, normalize_advantage=True, **kw),
    "pposgd": lambda env, **kw: PPOSGD("MlpPolicy", env, n_steps=N_STEPS, batch_size=64, n_epochs=2, **kw),
    # each rank's rollout one minibatch, and the union one minibatch of the one process: the same steps on both sides
    # (without advantage normalization, which each rank does on its own minibatch, as SB3 does on each minibatch)
    "pposgd_whole": lambda env, **kw: PPOSGD(
        "MlpPolicy", env, n_steps=N_STEPS, batch_size=N_STEPS * env.num_envs, n_epochs=2, normalize_advantage=False, **kw
    ),
    "ppokfac_joint": lambda env, **kw: PPOKFAC("MlpPolicy", env, n_steps=N_STEPS, critic_fit="joint", **kw),
    "ppokfac_kfac_critic": lambda env, **kw: PPOKFAC("MlpPolicy", env, n_steps=N_STEPS, critic_fit="kfac", **kw),
}


def _factors(optimizer: Any) -> dict[str, torch.Tensor]:
    if optimizer is None or not hasattr(optimizer, "factors"):
        return {}
    return {
        f"{name}.{side}": factor.value.clone()
        for name, (a, g) in optimizer.factors.items()
        for side, factor in (("A", a), ("G", g))
        if factor is not None and factor.value is not None
    }


def _record_gradients(optimizer: torch.optim.Optimizer) -> list[list[torch.Tensor]]:
    """Every step's gradients as ``step()`` receives them (after averaging and clipping)."""
    steps: list[list[torch.Tensor]] = []
    params = [p for group in optimizer.param_groups for p in group["params"]]
    optimizer.register_step_pre_hook(lambda *_: steps.append([p.grad.clone() for p in params if p.grad is not None]))
    return steps


def _init(rank: int, store: str, timeout_s: float = 60.0) -> None:
    torch.set_num_threads(1)
    dist.init_process_group(
        "gloo", init_method=f"file://{store}", rank=rank, world_size=2, timeout=datetime.timedelta(seconds=timeout_s)
    )


def _update_worker(rank: int, store: str, out: str, algo: str) -> None:
    """One learn() of one rollout on each rank, then (rank 0) the same update in one process on the union."""
    _init(rank, store)
    try:
        _patch_fisher_noise()
        model = ALGORITHMS[algo](make_vec_env("Pendulum-v1", n_envs=1), seed=0, distributed=Distributed())
        initial = {k: v.clone() for k, v in model.policy.state_dict().items()}
        lr0 = model.policy.optimizer.param_groups[0]["lr"]
        gradients = _record_gradients(model.policy.optimizer)
        rollout: dict[str, np.ndarray] = {}
        train = model.train

        def recorded_train() -> None:
            rollout.update({name: getattr(model.rollout_buffer, name).copy() for name in BUFFER_FIELDS})
            train()

        model.train = recorded_train  # type: ignore[method-assign]
        model.learn(N_STEPS)
        gathered: list[Any] = [None, None]
        dist.all_gather_object(gathered, rollout)
        result: dict[str, Any] = {
            "initial": initial,
            "params": {k: v.clone() for k, v in model.policy.state_dict().items()},
            "lr": model.policy.optimizer.param_groups[0]["lr"],
            "kl": getattr(model, "kl_after_update", None),
            "factors": _factors(model.policy.optimizer),
            "critic_factors": _factors(getattr(model, "critic_optimizer", None)),
            "rollouts_differ": not np.array_equal(gathered[0]["observations"], gathered[1]["observations"]),
            "gradients": gradients,
        }
        if rank == 0:
            # one process, two environments: environment r holds rank r's rollout
            reference = ALGORITHMS[algo](make_vec_env("Pendulum-v1", n_envs=2), seed=0)
            reference.policy.load_state_dict(initial)
            reference_gradients = _record_gradients(reference.policy.optimizer)
            buffer = reference.rollout_buffer
            for name in BUFFER_FIELDS:
                setattr(buffer, name, np.concatenate([gathered[0][name], gathered[1][name]], axis=1))
            buffer.full, buffer.generator_ready, buffer.pos = True, False, buffer.buffer_size
            reference.set_logger(configure(None, []))
            reference._current_progress_remaining = model._current_progress_remaining
            reference.train()
            result["reference"] = {
                "params": {k: v.clone() for k, v in reference.policy.state_dict().items()},
                "kl": getattr(reference, "kl_after_update", None),
                "factors": _factors(reference.policy.optimizer),
                "critic_factors": _factors(getattr(reference, "critic_optimizer", None)),
                "lr0": lr0,
                "gradients": reference_gradients,
            }
        torch.save(result, out)
    finally:
        dist.destroy_process_group()


def _learn_worker(rank: int, store: str, out: str, algo: str) -> None:
    """Three updates with VecNormalize on each rank; what each rank ends with."""
    _init(rank, store)
    try:
        recorder = RecordObservations(make_vec_env("Pendulum-v1", n_envs=1))
        env = VecNormalize(recorder)
        model = ALGORITHMS[algo](env, seed=0, distributed=Distributed())
        model.learn(3 * N_STEPS)
        seen = np.concatenate(recorder.seen)
        gathered: list[Any] = [None, None]
        dist.all_gather_object(gathered, seen)
        torch.save(
            {
                "params": {k: v.clone() for k, v in model.policy.state_dict().items()},
                "lr": model.policy.optimizer.param_groups[0]["lr"],
                "obs_rms": (env.obs_rms.mean.copy(), env.obs_rms.var.copy(), env.obs_rms.count),
                "ret_rms": (env.ret_rms.mean.copy(), env.ret_rms.var.copy(), env.ret_rms.count),
                "seen": gathered,
                "logged": sorted(model.logger.name_to_value) if rank == 1 else None,
                "outputs": len(model.logger.output_formats),
                "seed": model.seed,
            },
            out,
        )
    finally:
        dist.destroy_process_group()


FAULT_TIMEOUT_S = 10.0


def _fault_worker(rank: int, store: str, out: str, fault: str) -> None:
    """Rank 1 dies (or hangs) after its first update; rank 0 trains on and saves only if learn() returns."""
    _init(rank, store, FAULT_TIMEOUT_S)
    model = PPOKFAC("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=1), n_steps=N_STEPS, seed=0, distributed=True)
    if rank == 1:

        def inject(_locals: Any, _globals: Any) -> bool:
            if model._n_updates > 0:
                if fault == "hangs":
                    time.sleep(10 * FAULT_TIMEOUT_S)  # the test kills it once rank 0 is done
                os._exit(3)
            return True

        model.learn(10 * N_STEPS, callback=inject)
        return
    try:
        model.learn(10 * N_STEPS)
        model.save(Path(out).with_suffix(".zip"))
        torch.save({"error": None}, out)
    except Exception as error:  # what a rank left alone sees: gloo's error, after at most the group's timeout
        torch.save({"error": f"{type(error).__name__}: {error}"}, out)
    os._exit(0)  # a group whose peer is gone cannot be torn down cleanly


def _errors_worker(rank: int, store: str, out: str, algo: str) -> None:
    _init(rank, store)
    try:
        try:
            PPOSGD("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=1), target_kl=0.01, distributed=True)
            message = ""
        except ValueError as error:
            message = str(error)
        torch.save({"error": message}, out)
    finally:
        dist.destroy_process_group()


def _relative_difference(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.linalg.norm(a - b) / max(float(torch.linalg.norm(b)), 1e-12))


def _run_two(tmp_path: Path, worker: Any, algo: str, check: bool = True) -> list[dict]:
    outs = [str(tmp_path / f"rank{r}.pt") for r in range(2)]
    ctx = rank_context()
    processes = [ctx.Process(target=worker, args=(rank, str(tmp_path / "store"), outs[rank], algo)) for rank in range(2)]
    for process in processes:
        process.start()
    deadline = time.monotonic() + 240
    for process in processes if check else processes[:1]:  # a fault test waits for rank 0 alone
        process.join(max(1.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
    if not check:
        return [torch.load(path, weights_only=False) for path in outs if Path(path).exists()]
    assert all(p.exitcode == 0 for p in processes), [p.exitcode for p in processes]
    return [torch.load(path, weights_only=False) for path in outs]


# PPOKFAC's and ACKTR's default critic, by Adam in minibatches of 512: each rank's 256 samples are one minibatch, and so
# are the one process's 512, so that the ranks' averaged gradient is the one process's
@pytest.mark.parametrize("algo", ["ppokfac", "ppokfac_kfac_critic", "acktr", "ppokfac_joint"])
def test_two_ranks_take_the_update_of_one_process_on_the_union_of_their_samples(algo, tmp_path):
    ranks = _run_two(tmp_path, _update_worker, algo)
    assert ranks[0]["rollouts_differ"]  # seeded seed + rank: the ranks' samples are their own
    # the ranks agree to the bit
    for name, value in ranks[0]["params"].items():
        assert torch.equal(value, ranks[1]["params"][name]), name
    assert ranks[0]["lr"] == ranks[1]["lr"] and ranks[0]["kl"] == ranks[1]["kl"]
    # and they take one process's update on all the samples, to 1e-3 of each tensor's update: in one process,
    # only shuffling the batch's order (float32 sums in another order) moves the updates by up to 1.6e-4 of
    # their norm (the joint critic's); half of the samples would move them by far more
    reference = ranks[0]["reference"]
    for name, value in reference["params"].items():
        initial = ranks[0]["initial"][name]
        assert _relative_difference(ranks[0]["params"][name] - initial, value - initial) < 1e-3, name
    for key in ("factors", "critic_factors"):
        assert ranks[0][key].keys() == reference[key].keys()
        for name, value in reference[key].items():
            assert _relative_difference(ranks[0][key][name], value) < 1e-4, name
    assert ranks[0]["kl"] == pytest.approx(reference["kl"], rel=1e-4)
    # η adapted from the global KL, as the one process's KL would adapt it
    delta = (ACKTR if algo == "acktr" else PPOKFAC).trust_region  # each algorithm's default δ
    assert ranks[0]["lr"] == pytest.approx(KLAdaptiveLR(delta=delta).adapted(reference["lr0"], reference["kl"]))
    if algo == "ppokfac_kfac_critic":
        assert ranks[0]["critic_factors"]  # the critic's own K-FAC averaged its statistics too


def test_pposgd_s_ranks_step_on_the_averaged_then_clipped_gradient_of_the_union_minibatch(tmp_path):
    ranks = _run_two(tmp_path, _update_worker, "pposgd_whole")
    assert ranks[0]["rollouts_differ"]
    reference = ranks[0]["reference"]
    assert len(ranks[0]["gradients"]) == len(reference["gradients"]) == 2  # two epochs of one minibatch
    # Adam's step is blind to the gradient's scale: the gradients themselves are compared. Summed instead of averaged,
    # or clipped per rank before averaging, they would differ by far more than float32 sums in another order
    for step, (got, want) in enumerate(zip(ranks[0]["gradients"], reference["gradients"])):
        assert len(got) == len(want)
        for a, b, c in zip(got, ranks[1]["gradients"][step], want):
            assert torch.equal(a, b)
            assert _relative_difference(a, c) < 1e-4, step
    assert sum(float(g.pow(2).sum()) for g in reference["gradients"][0]) ** 0.5 == pytest.approx(0.5, rel=1e-5), (
        "the test must exercise the gradient clip"
    )
    for name, value in reference["params"].items():
        initial = ranks[0]["initial"][name]
        assert _relative_difference(ranks[0]["params"][name] - initial, value - initial) < 1e-3, name


@pytest.mark.parametrize("algo", ["ppokfac", "pposgd"])
def test_ranks_stay_identical_and_merge_vec_normalize_as_one_process(algo, tmp_path):
    ranks = _run_two(tmp_path, _learn_worker, algo)
    for name, value in ranks[0]["params"].items():
        assert torch.equal(value, ranks[1]["params"][name]), name
    assert ranks[0]["lr"] == ranks[1]["lr"]
    assert [r["seed"] for r in ranks] == [0, 1]
    # VecNormalize's observation statistics: those of one RunningMeanStd fed every rank's observations at once
    expected = RunningMeanStd(shape=ranks[0]["obs_rms"][0].shape)
    expected.update(np.concatenate(ranks[0]["seen"]))
    # the observations are float32, and so are the moments of each batch that RunningMeanStd folds in: summed in
    # another order (per rank, then merged), they differ by float32's rounding, up to 1.05e-6 of the variance here
    # (numpy 2.4); a statistic left out or counted twice moves them by far more
    for rank in ranks:
        mean, var, count = rank["obs_rms"]
        np.testing.assert_allclose(mean, expected.mean, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(var, expected.var, rtol=1e-5, atol=1e-7)
        assert count == pytest.approx(expected.count)
        assert count == pytest.approx(1e-4 + 2 * (3 * N_STEPS + 1))  # both ranks' steps and first resets
    for a, b in zip(ranks[0]["ret_rms"], ranks[1]["ret_rms"]):
        np.testing.assert_array_equal(a, b)
    # rank 1 writes no log
    assert ranks[1]["outputs"] == 0


@pytest.mark.parametrize("fault", ["dies", "hangs"])
@pytest.mark.fault(
    family="distributed",
    fault="a rank that dies (or hangs) during training",
    outcome="the other ranks stop with gloo's error (a hung peer: once the process group's timeout passes); no model is saved",
)
def test_a_rank_that_dies_or_hangs_stops_the_others_with_an_error_and_no_saved_model(fault, tmp_path):
    (rank0,) = _run_two(tmp_path, _fault_worker, fault, check=False)
    assert rank0["error"] is not None and "RuntimeError" in rank0["error"], rank0
    if fault == "hangs":  # stopped by the group's own timeout (gloo names it), not by the test's deadline
        assert f"Timed out waiting {int(FAULT_TIMEOUT_S * 1000)}ms" in rank0["error"], rank0
    assert not (tmp_path / "rank0.zip").exists()


@pytest.mark.fault(
    family="distributed",
    fault="PPOSGD's `target_kl` with data-parallel training (each rank would stop at its own minibatch)",
    outcome="`ValueError` naming it and the allowed value, on every rank",
)
def test_pposgd_rejects_target_kl_in_distributed_training(tmp_path):
    for rank in _run_two(tmp_path, _errors_worker, "pposgd"):
        assert "PPOSGD: invalid target_kl=0.01 with distributed training; allowed: None" in rank["error"]


@pytest.mark.parametrize("cls", [PPOKFAC, ACKTR, PPOSGD])
@pytest.mark.fault(
    family="distributed",
    fault="`distributed=True` in a process not started by torchrun, with no process group",
    outcome="`RuntimeError` saying to start the script with torchrun or to initialize a process group",
)
def test_distributed_without_torchrun_or_a_process_group_is_a_clear_error(cls, monkeypatch):
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(RuntimeError, match="start the script with torchrun"):
        cls("MlpPolicy", "Pendulum-v1", distributed=True)


@pytest.mark.parametrize("cls", [PPOKFAC, ACKTR, PPOSGD])
def test_invalid_distributed_names_the_allowed_values(cls):
    with pytest.raises(ValueError, match=rf"{cls.__name__}: invalid distributed='yes'; allowed: False \(one process\), True"):
        cls("MlpPolicy", "Pendulum-v1", distributed="yes")


def test_torchrun_trains_one_run_that_enjoy_plays_in_one_process(tmp_path, torchrun_lock):
    """``torchrun -m sb3_kfac.zoo train`` on 2 ranks: rank 0 writes the one run folder, ``-n`` is the total."""
    import subprocess
    import sys

    logs = tmp_path / "logs"
    train = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "-m", "sb3_kfac.zoo"]
    train += ["train", "--algo", "ppokfac", "--env", "Pendulum-v1", "-n", "8192", "-f", str(logs), "--seed", "0"]
    done = subprocess.run(train, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    runs = list((logs / "ppokfac").iterdir())
    assert [r.name for r in runs] == ["Pendulum-v1_1"]
    model = PPOKFAC.load(runs[0] / "Pendulum-v1.zip")
    assert model.distributed is None
    # the entry's 4 environments x 512 steps per update on each rank: 8192 in all is 2 updates of each rank's 2048
    assert model.num_timesteps == 4096 and model._n_updates == 2 * model.n_epochs
    assert (runs[0] / "Pendulum-v1" / "vecnormalize.pkl").exists()
    enjoy = [sys.executable, "-m", "sb3_kfac.zoo", "enjoy", "--algo", "ppokfac", "--env", "Pendulum-v1", "-f", str(logs)]
    played = subprocess.run([*enjoy, "--no-render", "-n", "300"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert played.returncode == 0 and "Mean reward" in played.stdout, played.stderr[-3000:]


def test_every_environment_of_every_rank_gets_a_seed_of_its_own():
    from types import SimpleNamespace

    from sb3_kfac.common.distributed import rank_seed

    n_envs = 4
    seeds = [rank_seed(7, SimpleNamespace(rank=r), n_envs) + i for r in range(3) for i in range(n_envs)]  # type: ignore[arg-type, operator]
    assert len(set(seeds)) == 3 * n_envs and seeds[0] == 7
    assert rank_seed(None, SimpleNamespace(rank=2), n_envs) is None and rank_seed(7, None, n_envs) == 7  # type: ignore[arg-type]
