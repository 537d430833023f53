"""Run a sweep of training runs (algorithms x environments x variants x seeds), resumable, in parallel.

Each run trains one of our algorithms with its packaged rl-zoo3 hyperparameters (``sb3_kfac/zoo/hyperparams``:
the single source of the settings), changed only by the variant's overrides, through rl-zoo3's experiment
manager: the same environment wrappers and normalization as ``sb3-kfac train``. A run lives in its own
process with one torch thread; as many run at once as ``--jobs`` (default: the number of cores).

Every run writes its learning curve as it goes, one row per iteration, to
``benchmarks/results/runs/<algo>__<env>__<variant>__<steps>k__s<seed>.csv``:

- ``timesteps``, ``iterations`` (policy updates: batches), ``gradient_steps`` (optimizer steps: SB3's n_updates);
- ``mean_return``: mean return of the last 100 training episodes, the report's measure (raw rewards, from
  the Monitor below VecNormalize), and ``episodes`` finished so far;
- ``wall_time`` and ``train_time`` (seconds, cumulative; ``train_time`` is the time in ``train()``);
- ``learning_rate`` (the adapted η of K-FAC runs; PPOSGD's scheduled one);
- ``kl``: the mean over the batch of KL(π_old ‖ π_new) across the whole update, the quantity the report's
  step-size rule reads. K-FAC runs measure it themselves (``kl_after_update``); for PPOSGD the harness
  measures the same thing around ``train()``, outside ``train_time``;
- ``trust_scale``: the last K-FAC step's trust-region scale ν (1: the KL clip did not bind; K-FAC runs only).
- ``policy_std``: the mean standard deviation of a Gaussian policy, exp(``log_std``) (empty for other policies;
  runs committed before the column existed lack it).
- ``kl_std``: the part of the update's KL that the change of a Gaussian policy's std accounts for,
  KL(N(μ_old, σ_old) ‖ N(μ_old, σ_new)) averaged over the batch; the rest of ``kl`` is the mean's,
  Σ (μ_new − μ_old)² / 2σ_new². Measured by the harness around ``train()`` (empty for other policies, for an
  update in which K-FAC took no step, and in runs committed before the column existed). In a data-parallel run it
  is rank 0's batch, where ``kl`` of a K-FAC run is the mean over the ranks.
- ``explained_variance``: 1 − Var(returns − values) / Var(returns) of the critic before the update, on the batch it
  has just collected (its prediction of returns it has not been fitted to: SB3's ``train/explained_variance``);
  ``fitted_explained_variance``: the same of the critic after the update, on the same batch (how well the update
  fitted it). Measured by the harness around ``train()``, rank 0's batch (empty in runs committed before the
  columns existed).

A group with ``world_size: N`` (N > 1) runs each of its runs data-parallel on N processes (torchrun on this
machine, gloo, :mod:`sb3_kfac.common.distributed`), named ``...__s<seed>__w<N>``: ``n_timesteps`` is the run's
total over the ranks, each rank collects ``n_steps`` per update, so an update uses N times as many samples. Its
curve is rank 0's: ``timesteps`` counts every rank's steps, ``mean_return`` and ``episodes`` are rank 0's
episodes, a sample of the same policy, and ``train_time`` is rank 0's. Such a run takes N of the ``--jobs`` (all
of them, and runs alone, where ``--jobs`` is below N).

A group with ``eval_freq: N`` also evaluates the policy every N steps (counted as ``timesteps``, at the end of the
first iteration past each multiple) on an environment of its own: ``eval_episodes`` (default 10) episodes of the
deterministic policy (the Gaussian's mean), observations normalized with the training statistics of that moment,
raw rewards, as SB3's ``EvalCallback`` and the TD3 paper's evaluations do. Rows go to ``<name>.eval.csv``:
``due`` (the multiple of N it stands for), ``timesteps``, ``mean_return``, ``std_return``, ``episodes``.
Evaluating draws nothing from the training's random streams, so a run's curve is the same with or without it.

A finished run also writes a ``.json`` beside its curve (settings, final return, times, machine, versions);
a run with a ``.json`` is skipped when the sweep is started again, so a sweep resumes where it stopped (a run
finished without evaluations stays so: evaluate new seeds instead). An unfinished run starts over. A ``.lock``
file marks a run in progress, so that two sweeps can share the work.

    python benchmarks/sweep.py benchmarks/sweeps/report.yml                 # every group
    python benchmarks/sweep.py benchmarks/sweeps/report.yml --groups epochs --jobs 1
    python benchmarks/sweep.py benchmarks/sweeps/report.yml --list          # what is done, what is left
    python benchmarks/sweep.py benchmarks/sweeps/report.yml --start-until 2026-12-17T05:40   # none starts later
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

RESULTS = Path(__file__).resolve().parent / "results" / "runs"
FIELDS = [
    "timesteps",
    "iterations",
    "gradient_steps",
    "episodes",
    "mean_return",
    "wall_time",
    "train_time",
    "learning_rate",
    "kl",
    "trust_scale",
    "policy_std",
    "kl_std",
    "explained_variance",
    "fitted_explained_variance",
]
EVAL_FIELDS = ["due", "timesteps", "mean_return", "std_return", "episodes"]


@dataclass(frozen=True)
class Run:
    algo: str
    env: str
    seed: int
    n_timesteps: int
    variant: str = "default"
    overrides: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    world_size: int = 1
    # evaluation leaves the training as it is: not part of a run's identity
    eval_freq: int = field(default=0, hash=False, compare=False)
    eval_episodes: int = field(default=10, hash=False, compare=False)

    @property
    def name(self) -> str:
        name = f"{self.algo}__{self.env}__{self.variant}__{self.n_timesteps // 1000}k__s{self.seed}"
        return name if self.world_size == 1 else f"{name}__w{self.world_size}"

    def path(self, results: Path, suffix: str) -> Path:
        return results / f"{self.name}{suffix}"

    def finished(self, results: Path) -> bool:
        """Its summary is written. A run finished without the evaluations a group asks for is not run again: its curve
        is committed, and a run again would be another sample of it (float rounding differs between versions)."""
        return self.path(results, ".json").exists()


# settings that are dicts of their own: a variant's keys go into the base's dict, not in place of it
NESTED = ("kfac_kwargs", "critic_kfac_kwargs", "adaptive_lr_kwargs")


def _base(group_name: str, group: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """A group's ``base``: per algorithm of the group, the settings its runs start from, under the variant's."""
    base = group.get("base") or {}
    if not isinstance(base, dict) or not all(isinstance(v, dict) for v in base.values()):
        raise SystemExit(f"group {group_name!r}: invalid base={base!r}; allowed: a mapping algo -> settings")
    unknown = set(base) - set(group["algos"])
    if unknown:
        raise SystemExit(f"group {group_name!r}: base names {sorted(unknown)}; allowed: its algos {group['algos']}")
    return base


def _merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    merged = {**base, **overrides}
    for key in NESTED:
        if isinstance(base.get(key), dict) and isinstance(overrides.get(key), dict):
            merged[key] = {**base[key], **overrides[key]}
    return merged


def load_sweep(path: Path, groups: list[str] | None) -> list[Run]:
    """The runs of a sweep file, in its order (groups, then envs, seeds, variants, algorithms), without repeats."""
    spec = yaml.safe_load(path.read_text())["groups"]
    unknown = set(groups or []) - set(spec)
    if unknown:
        raise SystemExit(f"unknown group(s) {sorted(unknown)}; allowed: {sorted(spec)}")
    runs: dict[Run, Run] = {}
    for group_name, group in spec.items():
        if groups and group_name not in groups:
            continue
        variants = group.get("variants") or {"default": {}}
        base = _base(group_name, group)
        world_size = group.get("world_size", 1)
        if not isinstance(world_size, int) or isinstance(world_size, bool) or world_size < 1:
            raise SystemExit(f"group {group_name!r}: invalid world_size={world_size!r}; allowed: an integer >= 1")
        eval_freq, eval_episodes = group.get("eval_freq", 0), group.get("eval_episodes", 10)
        for key, value, least in (("eval_freq", eval_freq, 0), ("eval_episodes", eval_episodes, 1)):
            if not isinstance(value, int) or isinstance(value, bool) or value < least:
                raise SystemExit(f"group {group_name!r}: invalid {key}={value!r}; allowed: an integer >= {least}")
        # environments outermost: an environment's seeds finish together, so its comparisons come first
        for env in group["envs"]:
            for seed in group["seeds"]:
                for variant, overrides in variants.items():
                    for algo in group["algos"]:
                        settings = _merge(base.get(algo, {}), overrides or {})
                        run = Run(
                            algo, env, seed, int(group["n_timesteps"]), variant, settings, world_size, eval_freq, eval_episodes
                        )
                        found = runs.get(run)
                        if found is None or (run.eval_freq and not found.eval_freq):  # the same run, evaluated
                            runs[run] = run
    return list(runs.values())


# ---------------------------------------------------------------------------------------------- one run (child)


def _policy_std(model: Any) -> str:
    """The mean standard deviation of a Gaussian policy's state-independent ``log_std``; empty for other policies."""
    log_std = getattr(model.policy, "log_std", None)
    if log_std is None:
        return ""
    return f"{log_std.detach().exp().mean().item():.6g}"


def std_kl(old: Any, new: Any) -> float | None:
    """KL(N(μ_old, σ_old) ‖ N(μ_old, σ_new)), the mean over the batch of the std's part of a Gaussian policy's KL,
    summed over action dimensions; None for other distributions.

    With r = σ_old² / σ_new², KL(N(μ_old, σ_old) ‖ N(μ_new, σ_new)) = Σ ½(r − 1 − log r) + Σ (μ_new − μ_old)² / 2σ_new²:
    the first sum is this part, the second the mean's.
    """
    from torch.distributions import Normal

    before, after = getattr(old, "distribution", None), getattr(new, "distribution", None)
    if not isinstance(before, Normal) or not isinstance(after, Normal):
        return None
    ratio = (before.scale / after.scale) ** 2
    part = 0.5 * (ratio - 1 - ratio.log())
    return float((part.sum(-1) if part.dim() > 1 else part).mean().item())


def run_one(run: Run, results: Path) -> None:
    import numpy as np
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.utils import explained_variance, obs_as_tensor
    from stable_baselines3.common.vec_env import VecEnv, sync_envs_normalization

    import sb3_kfac
    from sb3_kfac.common.kfac_update import mean_kl
    from sb3_kfac.zoo.exp_manager import KFACExperimentManager

    torch.set_num_threads(1)
    start = time.perf_counter()
    train_time = [0.0]
    measured_kl: list[float | None] = [None]
    measured_std_kl: list[float | None] = [None]
    measured_ev = [math.nan, math.nan]  # the critic's explained variance on the batch before and after the update

    class CurveWriter(BaseCallback):
        """One row per iteration, written when the iteration's train() is over (SB3 has no event after it)."""

        def __init__(self, file: Any, evaluation: Evaluation | None) -> None:
            super().__init__()
            self.writer = csv.DictWriter(file, FIELDS)
            self.file = file
            self.iterations = 0
            self.evaluation = evaluation

        def _write(self) -> None:
            model = self.model
            returns = [info["r"] for info in model.ep_info_buffer]
            kl = getattr(model, "kl_after_update", measured_kl[0])
            optimizer = getattr(model, "kfac_optimizer", None)
            self.iterations += 1
            self.writer.writerow(
                {
                    "timesteps": model.num_timesteps * world_size,
                    "iterations": self.iterations,
                    "gradient_steps": model._n_updates,
                    "episodes": self.n_episodes,
                    "mean_return": f"{np.mean(returns):.4f}" if returns else "",
                    "wall_time": f"{time.perf_counter() - start:.3f}",
                    "train_time": f"{train_time[0]:.4f}",
                    "learning_rate": f"{model.policy.optimizer.param_groups[0]['lr']:.6g}",
                    "kl": "" if kl is None else f"{kl:.6g}",
                    "trust_scale": "" if optimizer is None else f"{optimizer.last_trust_scale:.6g}",
                    "policy_std": _policy_std(model),
                    "kl_std": "" if measured_std_kl[0] is None else f"{measured_std_kl[0]:.6g}",
                    "explained_variance": f"{measured_ev[0]:.6g}",
                    "fitted_explained_variance": f"{measured_ev[1]:.6g}",
                }
            )
            self.file.flush()
            if self.evaluation is not None:
                self.evaluation.if_due(model, model.num_timesteps * world_size)

        def _on_training_start(self) -> None:
            self.n_episodes = 0

        def _on_rollout_start(self) -> None:
            if self.model.num_timesteps > 0:
                self._write()

        def _on_step(self) -> bool:
            self.n_episodes += sum(1 for info in self.locals["infos"] if "episode" in info)
            return True

        def _on_training_end(self) -> None:
            self._write()

    class Evaluation:
        """The deterministic policy's return on an environment of its own, every ``run.eval_freq`` steps."""

        def __init__(self, env: VecEnv, file: Any) -> None:
            self.env = env
            self.writer = csv.DictWriter(file, EVAL_FIELDS)
            self.writer.writeheader()
            self.file = file
            self.due = run.eval_freq
            self.last: float | None = None

        def if_due(self, model: Any, timesteps: int) -> None:
            if timesteps < self.due:
                return
            due = self.due
            while self.due <= timesteps:
                self.due += run.eval_freq
            sync_envs_normalization(model.get_env(), self.env)  # the training's observation statistics of now
            returns, _ = evaluate_policy(
                model, self.env, n_eval_episodes=run.eval_episodes, deterministic=True, return_episode_rewards=True
            )
            self.last = float(np.mean(returns))
            self.writer.writerow(
                {
                    "due": due,
                    "timesteps": timesteps,
                    "mean_return": f"{self.last:.4f}",
                    "std_return": f"{np.std(returns):.4f}",
                    "episodes": len(returns),
                }
            )
            self.file.flush()

    with tempfile.TemporaryDirectory() as log_folder, contextlib.ExitStack() as files:
        manager = KFACExperimentManager(
            argparse.Namespace(**asdict(run)),
            run.algo,
            run.env,
            log_folder,
            n_timesteps=run.n_timesteps,
            eval_freq=-1,
            hyperparams=dict(run.overrides),
            seed=run.seed,
            verbose=0,
            log_interval=-1,
        )
        model, saved_hyperparams = manager.setup_experiment()
        world_size = 1 if manager.distributed is None else manager.distributed.world_size
        if world_size != run.world_size:
            raise SystemExit(f"{run.name}: started on {world_size} process(es), its group asks for {run.world_size}")
        timed = model.train

        def policy_distribution(observations: Any) -> Any:
            with torch.no_grad():
                return copy.copy(model.policy.get_distribution(observations))

        def buffer_rows() -> Any:
            # read the buffer directly: its get() would draw a permutation and shift the run's random stream
            buffer = model.rollout_buffer
            if isinstance(buffer.observations, dict):
                return {key: obs.reshape((-1, *buffer.obs_shape[key])) for key, obs in buffer.observations.items()}
            return buffer.observations.reshape((-1, *buffer.obs_shape))

        def train() -> None:
            # the rows are read once, before train(): its first get() replaces them by a copy in another order
            # (environment-major), so the old and the new policy are compared on the same observations
            observations = obs_as_tensor(buffer_rows(), model.device)
            old = policy_distribution(observations)
            returns = model.rollout_buffer.returns.flatten()
            measured_ev[0] = explained_variance(model.rollout_buffer.values.flatten(), returns)
            began = time.perf_counter()
            timed()
            train_time[0] += time.perf_counter() - began
            new = policy_distribution(observations)
            with torch.no_grad():
                fitted = model.policy.predict_values(observations).cpu().numpy().flatten()
            measured_ev[1] = explained_variance(fitted, returns)
            skipped = hasattr(model, "kl_after_update") and model.kl_after_update is None  # K-FAC took no step
            measured_std_kl[0] = None if skipped else std_kl(old, new)
            if not hasattr(model, "kl_after_update"):
                measured_kl[0] = mean_kl(old, new)

        model.train = train  # type: ignore[method-assign]
        evaluation = None
        if run.eval_freq and manager.is_main:
            eval_file = files.enter_context(open(run.path(results, ".eval.csv"), "w", newline=""))
            eval_env = manager.create_envs(1, eval_env=True)
            eval_env.seed(run.seed + 100)  # its episodes start apart from the training's, as the TD3 paper's do
            evaluation = Evaluation(eval_env, eval_file)
        # a data-parallel run's other ranks write nothing
        with open(run.path(results, ".csv") if manager.is_main else os.devnull, "w", newline="") as file:
            writer = CurveWriter(file, evaluation)
            writer.writer.writeheader()
            # a data-parallel run's manager has divided n_timesteps over the ranks
            model.learn(manager.n_timesteps, callback=writer)
        model.env.close()
        if evaluation is not None:
            evaluation.env.close()
        returns = [info["r"] for info in model.ep_info_buffer]
    if torch.distributed.is_initialized():
        torch.distributed.barrier()  # no rank tears gloo down while another still talks to it
        torch.distributed.destroy_process_group()
    if not manager.is_main:
        return

    summary = {
        **asdict(run),
        "name": run.name,
        "final_return": float(np.mean(returns)) if returns else None,
        **({} if evaluation is None else {"final_eval_return": evaluation.last}),
        "timesteps": model.num_timesteps * world_size,
        "iterations": writer.iterations,
        "wall_time": time.perf_counter() - start,
        "train_time": train_time[0],
        "hyperparams": {key: str(value) for key, value in saved_hyperparams.items()},
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "versions": {"sb3_kfac": sb3_kfac.__version__, "torch": torch.__version__, "python": platform.python_version()},
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    run.path(results, ".json").write_text(json.dumps(summary, indent=1) + "\n")


# --------------------------------------------------------------------------------------------- the sweep (parent)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _take(run: Run, results: Path) -> bool:
    """Lock a run for this sweep; False if another live sweep holds it."""
    lock = run.path(results, ".lock")
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(lock.read_text() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _alive(pid):
                return False
            lock.unlink(missing_ok=True)  # left by a sweep that died
            continue
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return True
    return False


def _progress(run: Run, results: Path) -> int:
    try:
        with open(run.path(results, ".csv")) as file:
            rows = file.read().strip().splitlines()
        return int(rows[-1].split(",")[0]) if len(rows) > 1 else 0
    except (OSError, ValueError):
        return 0


def sweep(runs: list[Run], results: Path, jobs: int, status_every: float, start_until: float | None = None) -> int:
    """Run what is left of ``runs``, ``jobs`` processes at a time; no run starts after ``start_until`` (a time.time()),
    so that a session's end does not cut runs short: those left wait for the next sweep. Returns the failures."""
    results.mkdir(parents=True, exist_ok=True)
    pending = [r for r in runs if not r.finished(results)]
    to_do = len(pending)
    print(f"{len(runs)} runs, {len(runs) - to_do} finished before, {to_do} to do, {jobs} at a time")
    running: dict[Run, tuple[subprocess.Popen, float]] = {}
    failures = 0
    done = 0
    last_status = 0.0
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    try:
        while pending or running:
            if pending and start_until is not None and time.time() > start_until:
                print(f"past --start-until: {len(pending)} run(s) left to a later sweep", flush=True)
                pending.clear()
            while pending and sum(r.world_size for r in running) + min(pending[0].world_size, jobs) <= jobs:
                run = pending.pop(0)
                if run.finished(results) or not _take(run, results):
                    continue
                command = [sys.executable, __file__, "--run-one", json.dumps(asdict(run)), "--results", str(results)]
                if run.world_size > 1:
                    launch = ["-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={run.world_size}"]
                    command = [sys.executable, *launch, *command[1:]]
                with open(run.path(results, ".log"), "w") as log:  # the child keeps its own descriptor
                    process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=environment)
                # the lock names the run's own process from now on: a sweep stopped without its runs (kill -9)
                # leaves them running, and a sweep started next leaves them alone
                run.path(results, ".lock").write_text(str(process.pid))
                running[run] = (process, time.time())
            time.sleep(1.0)
            for run, (process, began) in list(running.items()):
                if process.poll() is None:
                    continue
                del running[run]
                run.path(results, ".lock").unlink(missing_ok=True)
                minutes = (time.time() - began) / 60
                if process.returncode == 0 and run.finished(results):
                    done += 1
                    final = json.loads(run.path(results, ".json").read_text())["final_return"]
                    print(f"[{done}/{to_do}] finished {run.name} in {minutes:.1f} min: final return {final}", flush=True)
                else:
                    failures += 1
                    print(f"FAILED {run.name} (exit {process.returncode}); see {run.path(results, '.log')}", flush=True)
            if running and time.time() - last_status > status_every:
                last_status = time.time()
                states = [f"{r.name} {100 * _progress(r, results) / r.n_timesteps:.0f}%" for r in running]
                print(f"  {len(pending)} waiting; running: " + ", ".join(states), flush=True)
    except KeyboardInterrupt:
        for run, (process, _) in running.items():
            process.terminate()
            process.wait()
            run.path(results, ".lock").unlink(missing_ok=True)
        raise
    return failures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep_file", nargs="?", type=Path, help="a sweep YAML (benchmarks/sweeps/)")
    parser.add_argument("--groups", nargs="+", help="run only these groups of the sweep file")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: the cores)")
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"where the runs go (default: {RESULTS})")
    parser.add_argument("--status-every", type=float, default=60.0, help="seconds between progress lines")
    parser.add_argument("--list", action="store_true", help="list the runs and whether they are done, then exit")
    parser.add_argument(
        "--start-until",
        help="local time (ISO 8601, e.g. 2026-12-17T05:40) after which no run starts; those running finish",
    )
    parser.add_argument("--run-one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.run_one:
        run_one(Run(**json.loads(args.run_one)), args.results)
        return
    if args.sweep_file is None:
        parser.error("a sweep file is needed")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    runs = load_sweep(args.sweep_file, args.groups)
    if args.list:
        for run in runs:
            state = "done" if run.finished(args.results) else "todo"
            print(f"{state}  {run.name}  {run.overrides or ''}")
        return
    start_until = None
    if args.start_until is not None:
        try:
            start_until = datetime.datetime.fromisoformat(args.start_until).timestamp()
        except ValueError:
            parser.error(f"--start-until must be a local time in ISO 8601 (2026-12-17T05:40), got {args.start_until!r}")
    raise SystemExit(1 if sweep(runs, args.results, args.jobs, args.status_every, start_until) else 0)


if __name__ == "__main__":
    main()
