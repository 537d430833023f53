"""Time in ``train()`` per iteration: PPOKFAC against PPOSGD on Hopper-v5, at the defaults and the report's settings.

The report (Sec. 4.4) says K-FAC optimizes faster because PPOKFAC needs 2 updates per batch (2 epochs of the
whole 2048-sample batch) where PPOSGD needs 320 (10 epochs of 32 minibatches of 64). Both algorithms learn in
this process on one torch thread, alternating one iteration (2048 steps) each, so that drifts of the machine
hit both; only ``train()`` is timed (rollouts excluded). ACKTR (1 K-FAC update per batch) is timed too. PPOKFAC
and ACKTR run twice: at their defaults (the critic fitted apart by Adam in 5 epochs of 512; ACKTR's by 5 K-FAC steps
per batch before 0.8.0, ``ACKTR-kfac-critic``) and with ``report_settings()`` (the report's joint critic).

The ``-f64`` settings decompose every factor in float64 (``float32_eigh_dim=None``), the optimizer's behaviour
before that option, and the ``-async`` ones in a background thread (``eigh_async=True``), which has a core of
its own only where the machine is otherwise idle: on wide networks they show what each saves.

``--phases`` also splits each K-FAC setting's ``train()`` into the actor's K-FAC steps, the critic's fit and the
eigendecompositions inside either (medians over the timed iterations): where a wide network's time goes.

    python benchmarks/bench_train_time.py [--iterations 20] [--env Hopper-v5]
    python benchmarks/bench_train_time.py --env Humanoid-v5 --net-arch 256 256 --iterations 8 \
        --settings PPOKFAC PPOKFAC-f64 PPOKFAC-async PPOKFAC-report PPOKFAC-report-f64 PPOKFAC-report-async PPOSGD
    python benchmarks/bench_train_time.py --env Humanoid-v5 --net-arch 256 256 --iterations 8 --phases \
        --settings PPOKFAC PPOKFAC-adam-critic-5x512 PPOKFAC-report PPOSGD
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import sb3_kfac.common.kfac_update as kfac_update
from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, report_settings
from sb3_kfac.kfac.factors import Factor


def _both_optimizers(kwargs: dict[str, Any], **setting: Any) -> dict[str, Any]:
    """The same settings with ``setting`` in the actor's K-FAC optimizer and, fitted apart by K-FAC, the critic's."""
    changed = {**kwargs, "kfac_kwargs": {**kwargs.get("kfac_kwargs", {}), **setting}}
    if kwargs.get("critic_fit") == "kfac":
        changed["critic_kfac_kwargs"] = {**kwargs.get("critic_kfac_kwargs", {}), **setting}
    return changed


SETTINGS: dict[str, tuple[type, dict[str, Any]]] = {
    "PPOKFAC": (PPOKFAC, {}),
    "PPOKFAC-f64": (PPOKFAC, _both_optimizers({}, float32_eigh_dim=None)),
    "PPOKFAC-report": (PPOKFAC, report_settings()),
    "PPOKFAC-report-f64": (PPOKFAC, _both_optimizers(report_settings(), float32_eigh_dim=None)),
    "PPOKFAC-async": (PPOKFAC, _both_optimizers({}, eigh_async=True)),
    "PPOKFAC-report-async": (PPOKFAC, _both_optimizers(report_settings(), eigh_async=True)),
    # the critic fitted by its own K-FAC (0.3.0-0.6.x's default); by Adam as PPOSGD fits its own (10 epochs of 64 at
    # 3e-4), and in fewer, larger steps (5 x 512 at 3e-3: the default since 0.7.0)
    "PPOKFAC-kfac-critic": (PPOKFAC, dict(critic_fit="kfac")),
    "PPOKFAC-adam-critic": (
        PPOKFAC,
        dict(critic_fit="adam", n_critic_epochs=10, critic_batch_size=64, critic_learning_rate=3e-4),
    ),
    "PPOKFAC-adam-critic-10x512": (
        PPOKFAC,
        dict(critic_fit="adam", n_critic_epochs=10, critic_batch_size=512, critic_learning_rate=2e-3),
    ),
    "PPOKFAC-adam-critic-5x512": (
        PPOKFAC,
        dict(critic_fit="adam", n_critic_epochs=5, critic_batch_size=512, critic_learning_rate=3e-3),
    ),
    "PPOSGD": (PPOSGD, {}),
    "ACKTR": (ACKTR, {}),
    "ACKTR-kfac-critic": (ACKTR, dict(critic_fit="kfac", kfac_kwargs=dict(free_curvature="exact"))),
    "ACKTR-report": (ACKTR, report_settings()),
}
DEFAULT_SETTINGS = ("PPOKFAC", "PPOKFAC-report", "PPOSGD", "ACKTR", "ACKTR-report")


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def timed_train(model, phase_times: PhaseTimes | None = None, phases: list[dict[str, float]] | None = None) -> list[float]:
    """Wrap ``model.train`` so that each call's wall time is appended to the returned list, and the time of its
    phases (where ``phase_times`` is installed) to ``phases``, a dict per call."""
    times: list[float] = []
    train = model.train

    def wrapper() -> None:
        totals: dict[str, float] = {}
        start = time.perf_counter()
        if phase_times is None:
            train()
        else:
            with phase_times.attributed(totals):
                train()
        times.append(time.perf_counter() - start)
        if phases is not None:
            phases.append(totals)

    model.train = wrapper
    return times


PHASES = ("actor K-FAC steps", "critic fit", "eigendecompositions")


class PhaseTimes:
    """Wall time of the phases of ``train()`` per call, for the models whose calls are :meth:`attributed` to them.

    The actor's steps and the critic's fit are timed around the two functions the shared K-FAC update calls, the
    eigendecompositions around ``Factor.decompose``, which runs inside either of the other two (a background thread's
    decompositions are not on the critical path and are not counted).
    """

    def __init__(self) -> None:
        self.current: dict[str, float] | None = None

    @contextmanager
    def attributed(self, totals: dict[str, float]) -> Iterator[None]:
        self.current = totals
        try:
            yield
        finally:
            self.current = None

    def timed(self, phase: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                if self.current is not None:
                    self.current[phase] = self.current.get(phase, 0.0) + time.perf_counter() - start

        return wrapper

    def install(self) -> None:
        """Time the phases wherever they run: the update looks its steps up in its module, so they are patched there."""
        kfac_update.kfac_step = self.timed(PHASES[0], kfac_update.kfac_step)  # type: ignore[assignment]
        kfac_update.fit_critic = self.timed(PHASES[1], kfac_update.fit_critic)  # type: ignore[assignment]
        Factor.decompose = self.timed(PHASES[2], Factor.decompose)  # type: ignore[method-assign]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=20, help="timed iterations per algorithm")
    parser.add_argument("--warmup", type=int, default=2, help="untimed iterations first")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--net-arch", type=int, nargs="+", default=None, help="hidden sizes of actor and critic")
    parser.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS), choices=sorted(SETTINGS))
    parser.add_argument("--phases", action="store_true", help="split the K-FAC settings' train() into its phases")
    args = parser.parse_args()
    if "PPOSGD" not in args.settings:
        parser.error("--settings must include PPOSGD, the reference of the ratios")
    torch.set_num_threads(1)

    models = {}
    arch = {} if args.net_arch is None else {"policy_kwargs": dict(net_arch=dict(pi=args.net_arch, vf=args.net_arch))}
    for name in args.settings:
        cls, kwargs = SETTINGS[name]
        env = VecNormalize(make_vec_env(args.env, n_envs=1, seed=args.seed))
        models[name] = cls("MlpPolicy", env, seed=args.seed, **kwargs, **arch)
    phase_times = PhaseTimes()
    if args.phases:
        phase_times.install()
    phases: dict[str, list[dict[str, float]]] = {name: [] for name in models}
    times = {name: timed_train(model, phase_times, phases[name]) for name, model in models.items()}
    for i in range(args.warmup + args.iterations):
        for model in models.values():
            model.learn(model.n_steps, reset_num_timesteps=i == 0)
        if i == args.warmup - 1:
            for series in [*times.values(), *phases.values()]:
                series.clear()

    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, torch {torch.__version__}, 1 thread")
    print(f"{args.env}, 2048 steps per iteration, {args.iterations} timed iterations after {args.warmup} warm-up ones")
    updates = {
        "PPOKFAC": "2 + 20 critic Adam steps on 512",
        "PPOKFAC-kfac-critic": "2 + 5 critic K-FAC steps",
        "PPOKFAC-f64": "2 + 20 critic Adam steps on 512",
        "PPOKFAC-report": "2 joint K-FAC steps",
        "PPOKFAC-report-f64": "2 joint K-FAC steps",
        "PPOKFAC-async": "2 + 20 critic Adam steps on 512",
        "PPOKFAC-report-async": "2 joint K-FAC steps",
        "PPOKFAC-adam-critic": "2 + 320 critic Adam steps on 64",
        "PPOKFAC-adam-critic-10x512": "2 + 40 critic Adam steps on 512",
        "PPOKFAC-adam-critic-5x512": "2 + 20 critic Adam steps on 512",
        "PPOSGD": "320 Adam steps on 64",
        "ACKTR": "1 + 20 critic Adam steps on 512",
        "ACKTR-kfac-critic": "1 + 5 critic K-FAC steps",
        "ACKTR-report": "1 joint K-FAC step",
    }
    medians = {name: statistics.median(series) for name, series in times.items()}
    print(f"{'algorithm':<27} {'updates per iteration':<32} {'train() median':>15} {'min':>9} {'max':>9} {'total':>9}")
    for name, series in times.items():
        print(
            f"{name:<27} {updates[name]:<32} {1e3 * medians[name]:>12.1f} ms {1e3 * min(series):>6.1f} ms "
            f"{1e3 * max(series):>6.1f} ms {sum(series):>7.2f} s"
        )
    for name in medians:
        if name != "PPOSGD":
            print(f"ratio {name}/PPOSGD (medians): {medians[name] / medians['PPOSGD']:.3f}")
    if args.phases:
        print("phases of train(), ms (median over the timed iterations), and / PPOSGD's train():")
        for name, calls in phases.items():
            if name == "PPOSGD" or not calls:
                continue
            cells = []
            for phase in PHASES:
                ms = 1e3 * statistics.median(call.get(phase, 0.0) for call in calls)
                cells.append(f"{phase} {ms:.1f} ({ms / (1e3 * medians['PPOSGD']):.3f})")
            print(f"  {name}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
