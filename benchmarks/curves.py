"""The runs of a sweep (benchmarks/sweep.py) as learning curves, and the measures read from a whole curve.

A run's curve is the report's measure, the mean return of the last 100 training episodes, against timesteps.
At a budget T: the **AUC**, the mean of the curve over (0, T] on a grid every 10k steps (how well it learns all
along), and the curve at T/2 and at T.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

GRID_STEP = 10_000


@dataclass
class Runs:
    """The finished seeds of one algorithm and variant on one environment, as curves."""

    algo: str
    variant: str
    env: str
    seeds: list[int] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    curves: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (timesteps, mean_return)
    train_times: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (timesteps, seconds in train())
    # (the multiple of the evaluation period each stands for, mean return of the deterministic policy's evaluation
    # episodes); empty where a run was not evaluated
    evaluations: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    kls: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (timesteps, the KL of each update)

    @property
    def n(self) -> int:
        return len(self.seeds)

    def only(self, seeds: set[int] | frozenset[int]) -> Runs:
        """These runs restricted to ``seeds``.

        :param seeds: the seeds to keep
        """
        keep = [i for i, seed in enumerate(self.seeds) if seed in seeds]
        return Runs(
            self.algo,
            self.variant,
            self.env,
            [self.seeds[i] for i in keep],
            [self.lengths[i] for i in keep],
            [self.curves[i] for i in keep],
            [self.train_times[i] for i in keep],
            [self.evaluations[i] for i in keep],
            [self.kls[i] for i in keep],
        )


def return_curve(rows: list[dict[str, str]]) -> tuple[np.ndarray, np.ndarray]:
    """The (timesteps, mean training return) curve of a run's CSV rows; rows logged before any episode ended are left
    out."""
    scored = [r for r in rows if r["mean_return"]]
    return np.array([float(r["timesteps"]) for r in scored]), np.array([float(r["mean_return"]) for r in scored])


def load(results: Path, budget: int) -> dict[tuple[str, str, str], Runs]:
    """Every finished 1-process run at least ``budget`` steps long, one per seed: the run of exactly that length where a
    seed has one, else its shortest longer run (read up to ``budget``)."""
    Curve = tuple[np.ndarray, np.ndarray]
    found: dict[tuple[str, str, str], list[tuple[int, int, Curve, Curve, Curve, Curve]]] = {}
    for summary_path in sorted(results.glob("*.json")):
        summary = json.loads(summary_path.read_text())
        # a data-parallel run (world_size > 1) is another setting than the 1-process run of the same name
        if summary["n_timesteps"] < budget or summary.get("world_size", 1) != 1:
            continue
        with open(summary_path.with_suffix(".csv")) as file:
            rows = list(csv.DictReader(file))
        curve = return_curve(rows)
        timed = [r for r in rows if r.get("train_time")]
        times = (np.array([float(r["timesteps"]) for r in timed]), np.array([float(r["train_time"]) for r in timed]))
        measured = [r for r in rows if r.get("kl")]
        kls = (np.array([float(r["timesteps"]) for r in measured]), np.array([float(r["kl"]) for r in measured]))
        evaluated = []
        if summary_path.with_suffix(".eval.csv").exists():
            with open(summary_path.with_suffix(".eval.csv")) as file:
                evaluated = list(csv.DictReader(file))
        evaluations = (np.array([float(r["due"]) for r in evaluated]), np.array([float(r["mean_return"]) for r in evaluated]))
        key = (summary["algo"], summary["variant"], summary["env"])
        found.setdefault(key, []).append((summary["n_timesteps"], summary["seed"], curve, times, evaluations, kls))
    settings = {}
    for key, runs in found.items():
        by_seed: dict[int, tuple[int, int, Curve, Curve, Curve, Curve]] = {}
        for run in sorted(runs, key=lambda r: -r[0]):  # shortest last: it wins
            by_seed[run[1]] = run
        chosen = [by_seed[seed] for seed in sorted(by_seed)]
        settings[key] = Runs(
            *key,
            [r[1] for r in chosen],
            [r[0] for r in chosen],
            [r[2] for r in chosen],
            [r[3] for r in chosen],
            [r[4] for r in chosen],
            [r[5] for r in chosen],
        )
    return settings


# ------------------------------------------------------------------------------------------------------ measures


def fmt(value: float) -> str:
    """A return as the pages print it: whole numbers from 100 up, one decimal below."""
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.1f}"


def grid(budget: int) -> np.ndarray:
    return np.arange(GRID_STEP, budget + 1, GRID_STEP, dtype=float)


def measures(curve: tuple[np.ndarray, np.ndarray], budget: int) -> dict[str, float]:
    """AUC (mean of the curve on the grid up to the budget), and the curve at half the budget and at the budget.

    Before a run's first finished episodes its curve takes its first value; between rows it is interpolated.
    """
    timesteps, returns = curve
    values = np.interp(grid(budget), timesteps, returns)
    return {
        "auc": float(values.mean()),
        "half": float(np.interp(budget / 2, timesteps, returns)),
        "end": float(np.interp(budget, timesteps, returns)),
    }


MEASURES = {"auc": "AUC", "half": "R@T/2", "end": "R@T"}


def at(runs: Runs, step: int) -> np.ndarray:
    """Each seed's curve at ``step``."""
    return np.array([float(np.interp(step, *curve)) for curve in runs.curves])


def max_average(runs: Runs, budget: int) -> float:
    """The maximum over the grid of the mean curve over seeds: the TD3 paper's "max average return"."""
    return float(np.array([np.interp(grid(budget), *curve) for curve in runs.curves]).mean(0).max())


def max_average_evaluation(runs: Runs, budget: int) -> tuple[float, int] | None:
    """The TD3 paper's "max average return" read on the deterministic policy's evaluation episodes: the maximum over
    the evaluations due up to ``budget`` of their mean over the seeds that were evaluated, and how many those are;
    None where no seed was.

    :param runs: the runs, some of them evaluated
    :param budget: the last evaluation period counted (an evaluation is due at a multiple of the period)
    """
    evaluated = [(due, returns) for due, returns in runs.evaluations if len(due)]
    if not evaluated:
        return None
    common = set.intersection(*({int(d) for d in due if d <= budget} for due, _ in evaluated))
    if not common:
        return None
    means = [np.mean([returns[due == d][0] for due, returns in evaluated]) for d in sorted(common)]
    return float(max(means)), len(evaluated)


def kl_quartiles(runs: Runs, start: int, stop: int) -> tuple[float, float, float] | None:
    """The quartiles of the updates' KL between ``start`` and ``stop`` steps, pooled over the seeds; None where no run
    recorded one there.

    :param runs: the runs
    :param start: the window's first step (excluded)
    :param stop: its last (included)
    """
    pooled = np.concatenate([kl[(t > start) & (t <= stop)] for t, kl in runs.kls] or [np.array([])])
    if not len(pooled):
        return None
    first, median, third = np.percentile(pooled, [25, 50, 75])
    return float(first), float(median), float(third)


def std_share(path: Path, updates: int) -> str:
    """The std's share of the KL summed over a run's first ``updates`` updates (its curve's ``kl_std`` over its
    ``kl``), and the policy's std after them, as text; where it cannot be read, why, in parentheses."""
    if not path.is_file():
        return "(no run)"
    with open(path) as file:
        rows = [r for r in csv.DictReader(file)][:updates]
    if len(rows) < updates:
        return f"(the run has {len(rows)} of the {updates} updates)"
    if "kl_std" not in rows[0]:
        return "(the run has no kl_std column)"
    # an update without a step has an empty kl and kl_std: it moved nothing, so it adds nothing to either sum
    moved = [r for r in rows if r["kl"] and r["kl_std"]]
    total = sum(float(r["kl"]) for r in moved)
    if not total:
        return "(no update moved the policy)"
    share = sum(float(r["kl_std"]) for r in moved) / total
    return f"{share:.2f} (std {float(rows[-1]['policy_std']):.2f} after them)"


def critic_and_std(path: Path) -> str:
    """A diagnosis run's critic and policy std, as text: the median over its updates (the first 5 left out, while the
    critic starts) of the critic's explained variance on each new batch (its curve's ``explained_variance``), and the
    policy's std and mean return at its end; where it cannot be read, why, in parentheses."""
    if not path.is_file():
        return "(no run)"
    with open(path) as file:
        rows = list(csv.DictReader(file))
    if "explained_variance" not in (rows[0] if rows else {}):
        return "(the run has no explained_variance column)"
    if len(rows) <= 5:
        return f"(the run has {len(rows)} updates)"
    explained = float(np.median([float(r["explained_variance"]) for r in rows[5:]]))
    end = rows[-1]
    return f"EV {explained:.2f}, std {float(end['policy_std']):.2f}, return {float(end['mean_return']):.0f}"


def train_time(runs: Runs, budget: int) -> float | None:
    """Mean over seeds of the seconds spent in train() up to the budget (None where a run did not record it)."""
    seconds = [float(np.interp(budget, t, s)) for t, s in runs.train_times if len(t)]
    return float(np.mean(seconds)) if len(seconds) == runs.n and runs.n else None


def per_seed(runs: Runs, budget: int, measure: str) -> np.ndarray:
    return np.array([measures(curve, budget)[measure] for curve in runs.curves])
