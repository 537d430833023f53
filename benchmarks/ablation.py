"""Turn the ablation runs (benchmarks/sweeps/ablation.yml) into docs/ablation.md and its plots.

The question: which of the differences between PPOKFAC's 0.2.0 settings and the report's code base closes
the gap to PPOSGD? Every run is read on its whole curve (the report's measure: mean return of the last 100
training episodes, against timesteps), at a fixed budget T (the screen: 500k steps):

- **AUC**: the mean of the curve over (0, T], on a grid every 10k steps: how well it learns all along;
- **R@T/2** and **R@T**: the curve at half the budget and at the end.

Each variant is compared with the 0.2.0 defaults on each environment and measure: the difference of the means
over seeds with Welch's 95% t interval, and Welch's p-value corrected by Holm's method over the variants of
that environment and measure (the family of one table column). The screen's rule, fixed before its runs:
for each variant, the **gap closed** on each environment is (AUC − AUC of the defaults) / (AUC of PPOSGD −
AUC of the defaults), 0 for the defaults and 1 for PPOSGD's level; the variants with the largest mean gap
closed over the environments go on to the 1M-step, 5-seed stage against PPOSGD.

Runs longer than T count with their first T steps: for a K-FAC run with the adapted learning rate nothing in
a run depends on its length, so these are the steps of a run of length T. For PPOSGD, whose learning rate
decays linearly over the run, they are the first half of a 1M-step run, the comparison that the 1M-step
stage makes.

    python benchmarks/ablation.py          # reads benchmarks/results/runs, writes docs/ablation.md + docs/ablation/*.png
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from curves import (  # noqa: E402
    GRID_STEP,
    MEASURES,
    Runs,
    at,
    grid,
    kl_quartiles,
    load,
    max_average,
    max_average_evaluation,
    per_seed,
    std_share,
    train_time,
)
from judging import ALPHA, gap_closed, holm, mean_ci, not_inferior, relative_change, verdict, welch  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "runs"
DIAGNOSTICS = ROOT / "benchmarks" / "results" / "diagnostics"
SWEEP = ROOT / "benchmarks" / "sweeps" / "ablation.yml"
DOCS = ROOT / "docs"
ENVS = ("Reacher-v5", "Hopper-v5", "HalfCheetah-v5")
MIN_SEEDS = 3
DEFAULTS = ("ppokfac", "default")
PPOSGD = ("pposgd", "default")
FINAL_BUDGET = 1_000_000
FINAL_SEEDS = 5
FINAL_CHECKPOINTS = (250_000, 500_000, 1_000_000)
# non-inferiority margin of the second stage, fixed before its runs: 10% of PPOSGD's mean (its absolute value)
MARGIN = 0.10
# the TD3 paper's Table 1 (Fujimoto et al. 2018): ACKTR's maximum average return over 1M steps, openai/baselines'
# code on the v1 environments
PUBLISHED_ACKTR = {"Hopper-v5": 2428.0, "Reacher-v5": -4.26, "InvertedDoublePendulum-v5": 9082.0}
# the third round: changes over 0.4.0's defaults (the second stage's chosen candidate), its own family of tests
THIRD_ROUND_GROUP = "screen_over_0_4"
DEFAULTS_0_4 = ("ppokfac", "kfac_critic_5+delta_0.01")
# the third round's choice at 1M steps x 5 seeds, against PPOSGD and 0.4.0's defaults, a family of its own
THIRD_ROUND_FINAL_GROUP = "final_over_0_4"
# the third round's choice, the fourth round's baseline
DELTA_0_02 = ("ppokfac", "kfac_critic_5+delta_0.02")
ACKTR_RULE_SEEDS = frozenset({0, 1, 2})


@dataclass(frozen=True)
class AcktrRule:
    """A rule between two of ACKTR's settings at 1M steps, fixed before the challenger's runs: ACKTR's default becomes
    the challenger if its mean AUC is higher than the incumbent's on more of the three environments.

    :param incumbent: the variant that stays ACKTR's default unless the rule says otherwise
    :param challenger: the variant tested against it
    :param between: what the two settings are, after "Between ACKTR's"
    :param before: whose runs the rule was written down before, after "written down before"
    :param challenger_name: the challenger, as the sentence that counts its environments names it
    """

    incumbent: str
    challenger: str
    between: str
    before: str
    challenger_name: str


# ACKTR's log_std stepped by its damping (its 0.3.0-0.4.0 default) and by its exact block
ACKTR_LOG_STD = AcktrRule(
    "kfac_critic_5+delta_0.01+log_std_damping",
    "kfac_critic_5+delta_0.01",
    "two `log_std` settings",
    "the exact block's runs",
    "`log_std` by its exact block",
)
# the actor's damping 0.01 (ACKTR's default) against 1.0 (PPOKFAC's sixth round's choice)
ACKTR_DAMPING = AcktrRule(
    "kfac_critic_5+delta_0.01",
    "kfac_critic_5+delta_0.01+damping_1",
    "damping 0.01 and 1.0",
    "the damping 1.0 runs",
    "damping 1.0",
)
ACKTR_RULES = (ACKTR_LOG_STD, ACKTR_DAMPING)


@dataclass(frozen=True)
class Round:
    """A round of changes over a baseline at the screen's budget: a family of tests of its own, and its rule.

    :param group: the sweep group that holds the round's changes
    :param ordinal: "third", "fourth", ...: its headings and the names of its figures
    :param baseline: (algorithm, variant) of the runs the changes are tested against
    :param baseline_name: the baseline's name in the table's header
    :param title: what the round changes, in its heading
    :param intro: the paragraph that says why these changes, fixed with the round
    :param seeds: the round's seeds: a change's runs of other seeds (a later stage's) stay out of its tests and rule
    :param facts: the figures the intro quotes, read from the runs: ``{name}`` in the intro becomes ``facts(runs)[name]``
    :param budget: the steps its runs are read up to; None: the screen's
    """

    group: str
    ordinal: str
    baseline: tuple[str, str]
    baseline_name: str
    title: str
    intro: tuple[str, ...]
    seeds: frozenset[int] = frozenset({0, 1, 2})
    facts: Callable[[dict[tuple[str, str, str], Runs]], dict[str, str]] = lambda settings: {}
    budget: int | None = None


THIRD_ROUND = Round(
    THIRD_ROUND_GROUP,
    "third",
    DEFAULTS_0_4,
    "0.4.0 defaults",
    "changes over 0.4.0's defaults",
    (
        "0.4.0's defaults (`kfac_critic_5+delta_0.01`, the second stage's choice) start slowly on Reacher (R@250k",
        "−10.4 against PPOSGD's −5.3; its return is mostly the control cost, and the policy's std falls more slowly",
        "than under PPOSGD) and trail PPOSGD on Hopper (R@250k 1506 against 1892). Each update's KL is held near δ",
        "(the trust region's ν is 1 in 99% of updates), about 0.01, where PPOSGD's runs at 0.012–0.026 up to",
        "250k steps on Reacher. The changes (`benchmarks/sweeps/ablation.yml`, group `screen_over_0_4`): δ 0.02",
        "with the trust region `kl_clip` scaled with it, and 4 epochs instead of 2 at δ 0.01.",
        "",
        "Each is tested against the first {budget} steps of 0.4.0's 1M-step runs (every seed they have), as the",
        "screen tests against the 0.2.0 defaults: Welch's interval, Holm's correction over this round's variants",
        "per environment and measure, a family of its own. **The rule** (fixed before the round's runs): the",
        "change with the largest mean over the three environments of ΔAUC / |PPOSGD's AUC| goes on to the 1M-step,",
        "5-seed stage against PPOSGD, if that mean is above 0; otherwise none does.",
    ),
)


def _reacher_kl(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """The quartiles of the KL per update between 200k and 500k steps on Reacher that motivated δ 0.04: PPOSGD's and
    δ 0.02's."""

    def quartiles(setting: tuple[str, str]) -> str:
        runs = settings.get((*setting, "Reacher-v5"))
        found = None if runs is None else kl_quartiles(runs, 200_000, 500_000)
        if runs is None or found is None:
            return "(no runs)"
        return "/".join(f"{q:.3f}" for q in found) + f" ({runs.n} seeds)"

    return {"pposgd_kl": quartiles(PPOSGD), "baseline_kl": quartiles(DELTA_0_02)}


FOURTH_ROUND = Round(
    "screen_over_delta_0_02",
    "fourth",
    DELTA_0_02,
    "δ 0.02",
    "changes over the third round's choice",
    (
        "Two changes over the third round's choice (`kfac_critic_5+delta_0.02`; `benchmarks/sweeps/ablation.yml`, group",
        "`screen_over_delta_0_02`):",
        "",
        "- `kfac_critic_5+delta_0.02+weight_decay_damping`: the policy's weight decay (3e-4) in the damping only,",
        "  as the reference's K-FAC (old_acktr_cont's `kfac.py`) has it, with no L2 term in the gradient. With the L2",
        "  term the weights are pulled to 0 by about η·wd/λ per step along the flattest directions of the Fisher.",
        "- `kfac_critic_5+delta_0.04`: δ 0.04 with `kl_clip` 0.04. From δ 0.01 to 0.02 Reacher's AUC at 500k rose",
        "  from −18.7 to −14.3, and between 200k and 500k steps on Reacher PPOSGD's KL per update has the quartiles",
        "  {pposgd_kl} where δ 0.02 holds it at {baseline_kl}.",
        "",
        "Each is tested against δ 0.02's runs at {budget} (every seed they have), as the third round tests against",
        "0.4.0's defaults, a family of its own. **The rule** (fixed before the round's runs): the change with the",
        "largest mean over the three environments of ΔAUC / |PPOSGD's AUC| goes on to a 1M-step, 5-seed stage, if",
        "that mean is above 0; otherwise none does.",
    ),
    facts=_reacher_kl,
)


def _hopper_early_and_late(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Hopper's mean returns at 250k and at 1M steps of δ 0.02 against 0.4.0's δ 0.01, which motivated annealing δ."""
    found = [settings.get((*setting, "Hopper-v5")) for setting in (DELTA_0_02, DEFAULTS_0_4)]
    runs = [r for r in found if r is not None]
    if len(runs) < len(found):
        return {"early": "(no runs)", "late": "(no runs)", "seeds": "(no runs)"}
    facts = {
        name: " against ".join(f"{at(r, step).mean():.0f}" for r in runs)
        for name, step in (("early", 250_000), ("late", FINAL_BUDGET))
    }
    return {**facts, "seeds": " and ".join(str(r.n) for r in runs)}


FIFTH_ROUND = Round(
    "screen_annealed_delta",
    "fifth",
    DEFAULTS_0_4,
    "0.4.0 defaults",
    "the trust region annealed over the run",
    (
        "PPOSGD anneals its learning rate linearly to 0 over the run (`lin_3e-4`); PPOKFAC holds each update's KL",
        "near a constant δ to the end. On Hopper δ 0.02 learns faster early than 0.4.0's δ 0.01 and ends lower",
        "(means over {seeds} seeds: R@250k {early}, R@1M {late}). The changes (`benchmarks/sweeps/ablation.yml`, group",
        "`screen_annealed_delta`): δ annealed linearly to 0 over the run (`KLAdaptiveLR`'s `delta: lin_…`), from",
        "0.02 (on average 0.01, as 0.4.0's) and from 0.04 (on average 0.02), each with `kl_clip` at its start.",
        "An annealed δ depends on the run's length, so this round runs at 1M steps, not at the screen's 500k.",
        "",
        "Each is tested against 0.4.0's defaults' 1M-step runs (every seed they have), a family of its own, as the",
        "third round. **The rule** (fixed before the round's runs): the change with the largest mean over the three",
        "environments of ΔAUC / |PPOSGD's AUC| goes on to seeds 3 and 4 (the 1M-step, 5-seed stage), if that mean",
        "is above 0; otherwise none does.",
    ),
    facts=_hopper_early_and_late,
    budget=FINAL_BUDGET,
)


def _damping_kl_split(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """The std's share of the KL over Reacher's first 40 updates in the KL-split diagnosis (one seed each)."""
    return {
        name: std_share(DIAGNOSTICS / f"{algo}__Reacher-v5__{variant}__100k__s0.csv", 40)
        for name, (algo, variant) in {
            "pposgd": PPOSGD,
            "defaults": ("ppokfac", "default"),
            "damping_0_1": ("ppokfac", "damping_0.1"),
            "damping_1": ("ppokfac", "damping_1"),
        }.items()
    }


SIXTH_ROUND = Round(
    "screen_damping",
    "sixth",
    DEFAULTS_0_4,
    "0.4.0 defaults",
    "the actor's damping",
    (
        "Reacher's return is the fingertip's distance plus the control cost Σ a² per step, actions clipped to",
        "[−1, 1]: at the start (std 1) the control cost of exploration alone is about 52 per episode (E[min(a², 1)] =",
        "0.52 per dimension, 2 dimensions, 50 steps) of the returns' −59, so the early curve depends on how fast the",
        "std falls. How each update's KL divides between the mean and the std (the curves' `kl_std`;",
        "`benchmarks/sweeps/diagnose_kl_split.yml`, one seed each, the std's share of the KL summed over the first",
        "40 updates): PPOSGD {pposgd}, 0.4.0's defaults {defaults}. The round's hypothesis: K-FAC divides the",
        "gradient by the Fisher's eigenvalues plus the damping, so the directions where the Fisher is flat, where a",
        "2048-sample gradient is least certain, take large steps and spend KL that the std could use; a larger",
        "damping bounds them. In the same diagnosis, with the actor's damping at 0.1 the std's share is",
        "{damping_0_1}, at 1.0 {damping_1}. The changes (`benchmarks/sweeps/ablation.yml`, group `screen_damping`):",
        "the actor's K-FAC damping (0.01, the report's code's) at 0.1 (the critic's, and sb3-contrib TRPO's",
        "conjugate-gradient damping) and at 1.0, over 0.4.0's defaults.",
        "",
        "Each is tested against the first {budget} steps of 0.4.0's 1M-step runs (every seed they have), a family of",
        "its own, as the third round. **The rule** (fixed before the round's runs): the change with the largest mean",
        "over the three environments of ΔAUC / |PPOSGD's AUC| goes on to the 1M-step, 5-seed stage, if that mean is",
        "above 0; otherwise none does.",
    ),
    facts=_damping_kl_split,
)
ROUNDS = (THIRD_ROUND, FOURTH_ROUND, FIFTH_ROUND, SIXTH_ROUND)


@dataclass(frozen=True)
class Stage:
    """A round's choice at 1M steps × 5 seeds: against PPOSGD (the second stage's verdicts, a family of its own),
    against 0.4.0's defaults, and the rule between the two.

    :param group: the sweep group that holds the stage's runs
    :param after: the round whose choice it runs; the stage's section follows that round's
    :param figures: the prefix of its figures' names
    :param rule_as: the rule it follows, in "(fixed before this stage's runs, as ...)"
    """

    group: str
    after: Round
    figures: str
    rule_as: str


THIRD_STAGE = Stage(THIRD_ROUND_FINAL_GROUP, THIRD_ROUND, "over_0_4", "the one between ACKTR's two `log_std` settings")
FOURTH_STAGE = Stage("final_over_delta_0_02", FOURTH_ROUND, "over_delta_0_02", "the third round's 1M stage")
SIXTH_STAGE = Stage("final_damping", SIXTH_ROUND, "damping", "the third round's 1M stage")
STAGES = (THIRD_STAGE, FOURTH_STAGE, SIXTH_STAGE)


# ---------------------------------------------------------------------------------------------------------- page


def label(runs: Runs) -> str:
    """The name of a setting on the page."""
    if (runs.algo, runs.variant) == DEFAULTS:
        return "PPOKFAC 0.2.0 defaults"
    if (runs.algo, runs.variant) == PPOSGD:
        return "PPOSGD"
    if (runs.algo, runs.variant) == DEFAULTS_0_4:
        return f"PPOKFAC 0.4.0 defaults ({runs.variant})"
    return runs.variant if runs.algo == "ppokfac" else f"{runs.algo} {runs.variant}"


def fmt(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.1f}"


def plot(env: str, settings: list[Runs], budget: int, path: Path, baseline: tuple[str, str] = DEFAULTS) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    points = grid(budget)
    for runs in settings:
        ys = np.array([np.interp(points, *curve) for curve in runs.curves])
        style = dict(color="black", lw=2) if (runs.algo, runs.variant) == PPOSGD else {}
        style = dict(color="grey", lw=2, ls="--") if (runs.algo, runs.variant) == baseline else style
        ax.plot(points, ys.mean(0), label=f"{label(runs)} ({runs.n})", **style)
    ax.set_title(f"{env}: mean over seeds")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("mean return, last 100 episodes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ablation_variants(sweep_file: Path) -> set[str]:
    """The variants of the ablation's screen: the family of comparisons (runs of other sweeps, and the third
    round's, which asks another question, stay out of it)."""
    groups = yaml.safe_load(sweep_file.read_text())["groups"]
    return {
        variant
        for name, group in groups.items()
        if int(group.get("n_timesteps", 0)) < FINAL_BUDGET and name not in {r.group for r in ROUNDS}
        for variant in group.get("variants", {})
    }


def final_settings(sweep_file: Path) -> set[tuple[str, str]]:
    """The (algorithm, variant) pairs of the ablation's second stage: its groups of 1M steps or more."""
    groups = yaml.safe_load(sweep_file.read_text())["groups"]
    return {
        (algo, variant)
        for name, group in groups.items()
        if int(group.get("n_timesteps", 0)) >= FINAL_BUDGET
        and name not in {stage.group for stage in STAGES}
        and name not in {r.group for r in ROUNDS}
        for variant in group.get("variants", {})
        for algo in group["algos"]
    }


def stage_variants(sweep_file: Path, stage: Stage) -> set[str]:
    """The variants of one round's 1M-step stage."""
    groups = yaml.safe_load(sweep_file.read_text())["groups"]
    return set(groups.get(stage.group, {}).get("variants", {}))


def _short(value: float) -> str:
    return f"{value:.2f}".rstrip("0").rstrip(".")


def screen_rows(
    settings: dict[tuple[str, str, str], Runs],
    env: str,
    budget: int,
    variants: set[str],
    baseline: tuple[tuple[str, str], str] = (DEFAULTS, "defaults"),
    score: tuple[str, Callable[[float, float, float], float]] = ("gap closed (AUC)", gap_closed),
    fixed_family: bool = False,
) -> tuple[list[Runs], list[str]]:
    """The table of one environment: PPOSGD, the ``baseline`` (its key and its name in the header), then each of
    ``variants`` with enough seeds, each tested against the baseline; the last column is ``score`` (its name,
    and its value from the AUC means of the variant, the baseline and PPOSGD). Holm's family: the variants shown,
    or with ``fixed_family`` all of ``variants``, one still short of its seeds counting with p = 1."""
    reference, defaults = settings.get((*PPOSGD, env)), settings.get((*baseline[0], env))
    if reference is None or defaults is None or reference.n < MIN_SEEDS or defaults.n < MIN_SEEDS:
        return [], []
    chosen = sorted(
        (s for (algo, variant, e), s in settings.items() if algo == "ppokfac" and e == env and variant in variants),
        key=lambda s: s.variant,
    )
    chosen = [s for s in chosen if s.n >= MIN_SEEDS]
    tests = {m: [welch(per_seed(v, budget, m), per_seed(defaults, budget, m)) for v in chosen] for m in MEASURES}
    padding = [1.0] * (len(variants) - len(chosen)) if fixed_family else []
    adjusted = {m: holm([t[3] for t in tests[m]] + padding)[: len(chosen)] if tests[m] else [] for m in MEASURES}
    header = f"| setting | seeds | AUC mean [95% CI] | R@T/2 | R@T | ΔAUC vs {baseline[1]} [95% CI], Holm p | ΔR@T, Holm p |"
    lines = [header + f" {score[0]} |", "|---|---|---|---|---|---|---|---|"]
    ref_auc, def_auc = per_seed(reference, budget, "auc").mean(), per_seed(defaults, budget, "auc").mean()
    for i, runs in enumerate([reference, defaults, *chosen]):
        auc = per_seed(runs, budget, "auc")
        low, high = mean_ci(auc)
        cells = [
            label(runs),
            str(runs.n),
            f"{fmt(auc.mean())} [{fmt(low)}, {fmt(high)}]",
            fmt(per_seed(runs, budget, "half").mean()),
            fmt(per_seed(runs, budget, "end").mean()),
        ]
        if i < 2:
            cells += ["", "", _short(score[1](auc.mean(), def_auc, ref_auc))]
        else:
            d, lo, hi, _ = tests["auc"][i - 2]
            d_end, lo_end, hi_end, _ = tests["end"][i - 2]
            cells += [
                f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}], {adjusted['auc'][i - 2]:.2f}",
                f"{fmt(d_end)} [{fmt(lo_end)}, {fmt(hi_end)}], {adjusted['end'][i - 2]:.2f}",
                f"{score[1](auc.mean(), def_auc, ref_auc):.2f}",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return [reference, defaults, *chosen], lines + [""]


def _k(step: int) -> str:
    return f"{step // 1000}k" if step < 1_000_000 else f"{step / 1e6:g}M"


def _compare_fixed_family(
    settings: dict[tuple[str, str, str], Runs], chosen: list[str], reference: tuple[str, str], budget: int
) -> tuple[list[tuple[str, str, str, np.ndarray, np.ndarray]], list[tuple[float, float, float, float]], list[float], int]:
    """PPOKFAC's ``chosen`` variants against ``reference`` on the AUC and R@T, wherever both have their seeds.

    Returns the comparisons (env, variant, measure, per-seed values of each side), Welch's test of each, its
    Holm-adjusted p over the family fixed in advance (variant × environment × 2 measures; one still short of its
    seeds counts with p = 1), and the family's size.
    """
    family = len(chosen) * len(ENVS) * 2
    compared = []
    for env in ENVS:
        theirs = settings.get((*reference, env))
        for variant in chosen:
            runs = settings.get(("ppokfac", variant, env))
            if theirs is not None and runs is not None and min(runs.n, theirs.n) >= FINAL_SEEDS:
                for measure in ("auc", "end"):
                    compared.append(
                        (env, variant, measure, per_seed(runs, budget, measure), per_seed(theirs, budget, measure))
                    )
    tests = [welch(mine, other) for *_, mine, other in compared]
    adjusted = holm([t[3] for t in tests] + [1.0] * (family - len(compared)))
    return compared, tests, adjusted, family


def final_rows(
    settings: dict[tuple[str, str, str], Runs],
    candidates: set[tuple[str, str]],
    budget: int,
    shown_baseline: tuple[str, str] = DEFAULTS,
) -> tuple[list[str], dict[str, list[Runs]]]:
    """The second stage's table: PPOKFAC's candidates against PPOSGD at ``budget`` steps on each environment, with
    ``shown_baseline``'s runs beside them.

    The family, fixed in advance, is every comparison the table will hold: candidate × environment × {AUC, R@T}.
    A comparison without its seeds yet counts in Holm's correction with p = 1 and gets no verdict. A candidate
    is *not inferior* where Welch's one-sided bound (at the Bonferroni level α/m over the same family) puts its
    mean above (1 − MARGIN) of PPOSGD's level (``not_inferior``).
    """
    chosen = sorted(variant for algo, variant in candidates if algo == "ppokfac")
    compared, tests, adjusted, family = _compare_fixed_family(settings, chosen, PPOSGD, budget)
    results = {}
    for (env, variant, measure, mine, theirs), test, p_value in zip(compared, tests, adjusted):
        low, ok = not_inferior(mine, theirs, MARGIN, ALPHA / family)
        results[(env, measure, variant)] = (test, p_value, low, verdict(test[0], p_value, ok))
    header = "| env | setting | seeds | AUC mean [95% CI] | " + " | ".join(f"R@{_k(c)}" for c in FINAL_CHECKPOINTS)
    lines = [
        header + " | ΔAUC vs PPOSGD [95% CI], Holm p, NI bound | ΔR@1M vs PPOSGD [95% CI], Holm p, NI bound |",
        "|---|---|---|---|" + "---|" * len(FINAL_CHECKPOINTS) + "---|---|",
    ]
    shown: dict[str, list[Runs]] = {}
    for env in ENVS:
        rows = [settings.get((*PPOSGD, env)), settings.get((*shown_baseline, env))]
        rows += [settings.get(("ppokfac", variant, env)) for variant in chosen]
        present = [r for r in rows if r is not None]
        if len(present) < 3 or rows[0] is None:
            continue
        shown[env] = present
        for runs in present:
            auc = per_seed(runs, budget, "auc")
            low, high = mean_ci(auc)
            cells = [env, label(runs), str(runs.n), f"{fmt(auc.mean())} [{fmt(low)}, {fmt(high)}]"]
            cells += [fmt(at(runs, c).mean()) for c in FINAL_CHECKPOINTS]
            for measure in ("auc", "end"):
                found = results.get((env, measure, runs.variant)) if runs.algo == "ppokfac" else None
                if found is None:
                    waiting = runs.algo == "ppokfac" and runs.variant in chosen
                    cells.append(f"*(needs {FINAL_SEEDS} seeds of both)*" if waiting else "")
                    continue
                (d, lo, hi, _), p_value, ni_low, word = found
                cells.append(f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}], {p_value:.2f}, {fmt(ni_low)}: **{word}**")
            lines.append("| " + " | ".join(cells) + " |")
    return lines + [""], shown


def against_defaults_rows(
    settings: dict[tuple[str, str, str], Runs],
    candidates: set[tuple[str, str]],
    budget: int,
    defaults: tuple[tuple[str, str], str] = (DEFAULTS, "0.2.0 defaults"),
) -> list[str]:
    """PPOKFAC's candidates against ``defaults`` (their key and their name) at ``budget`` steps: what changing the
    defaults changed.

    Welch's test on the AUC and on R@T, Holm's correction over a family fixed in advance (candidate × environment
    × the two measures; one still short of its seeds counts with p = 1).
    """
    chosen = sorted(variant for algo, variant in candidates if algo == "ppokfac")
    compared, tests, adjusted, _ = _compare_fixed_family(settings, chosen, defaults[0], budget)
    cells: dict[tuple[str, str], list[str]] = {}
    for (env, variant, _, _, _), (d, lo, hi, _), p_value in zip(compared, tests, adjusted):
        word = ("ahead" if d > 0 else "behind") if p_value < ALPHA else "not separated"
        cells.setdefault((env, variant), []).append(f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}], {p_value:.2f}: {word}")
    name = defaults[1]
    lines = [
        f"| env | setting | ΔAUC vs {name} [95% CI], Holm p | ΔR@{_k(budget)} vs {name} [95% CI], Holm p |",
        "|---|---|---|---|",
    ]
    for (env, variant), row in cells.items():
        lines.append(f"| {env} | {variant} | " + " | ".join(row) + " |")
    return lines + [""] if cells else [f"*(the {name} and a candidate have {FINAL_SEEDS} seeds nowhere yet)*", ""]


def acktr_rows(settings: dict[tuple[str, str, str], Runs], candidates: set[tuple[str, str]], budget: int) -> list[str]:
    """ACKTR's defaults and candidates at ``budget`` steps beside the TD3 paper's ACKTR figures."""
    variants = ["default", *sorted(variant for algo, variant in candidates if algo == "acktr")]
    lines = [
        f"| env | setting | seeds | AUC mean | R@{_k(budget)} mean [95% CI] | max average return | max average evaluation "
        "return | published (TD3 paper) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for env, published in PUBLISHED_ACKTR.items():
        for variant in variants:
            runs = settings.get(("acktr", variant, env))
            if runs is None:
                continue
            end = at(runs, budget)
            low, high = mean_ci(end)
            name = "ACKTR 0.2.0 defaults" if variant == "default" else f"ACKTR {variant}"
            cells = [env, name, str(runs.n), fmt(per_seed(runs, budget, "auc").mean())]
            evaluated = max_average_evaluation(runs, budget)
            cells += [f"{fmt(end.mean())} [{fmt(low)}, {fmt(high)}]", fmt(max_average(runs, budget))]
            cells += ["—" if evaluated is None else f"{fmt(evaluated[0])} ({evaluated[1]} seeds)", f"{published:g}"]
            lines.append("| " + " | ".join(cells) + " |")
    return lines + [""] + [line for rule in ACKTR_RULES for line in acktr_rule(settings, budget, rule)]


def _ahead_on(pairs: dict[str, tuple[Runs, Runs]], budget: int) -> list[str]:
    """The environments where the first setting's mean AUC is above the second's, the measure both rules between two
    settings count.

    :param pairs: per environment, (the setting, the one it is set against)
    :param budget: the AUC's horizon
    """
    return [
        env
        for env, (mine, base) in pairs.items()
        if per_seed(mine, budget, "auc").mean() > per_seed(base, budget, "auc").mean()
    ]


def acktr_rule(settings: dict[tuple[str, str, str], Runs], budget: int, rule: AcktrRule) -> list[str]:
    """One of ACKTR's rules between two settings (``AcktrRule``), read on the seeds it was written for."""
    # later seeds of a setting (final_acktr_evaluated's) leave it as it was
    runs = {
        (v, env): None if found is None else found.only(ACKTR_RULE_SEEDS)
        for v in (rule.incumbent, rule.challenger)
        for env in PUBLISHED_ACKTR
        for found in [settings.get(("acktr", v, env))]
    }
    if any(r is None or r.n < MIN_SEEDS for r in runs.values()):
        return [
            f"*(the rule between `{rule.incumbent}` and `{rule.challenger}` waits for {MIN_SEEDS} seeds of each on every"
            " environment)*",
            "",
        ]
    ahead = _ahead_on({env: (runs[(rule.challenger, env)], runs[(rule.incumbent, env)]) for env in PUBLISHED_ACKTR}, budget)
    chosen = rule.challenger if len(ahead) * 2 > len(PUBLISHED_ACKTR) else rule.incumbent
    return [
        f"Between ACKTR's {rule.between} the rule (written down before {rule.before}) takes the one",
        f"whose mean AUC is higher on more of the three environments: {rule.challenger_name} is ahead on",
        f"{len(ahead)} of 3 ({', '.join(ahead) or 'none'}), so the rule takes **`{chosen}`**.",
        "",
    ]


def final_section(
    settings: dict[tuple[str, str, str], Runs], candidates: set[tuple[str, str]], budget: int, figures: Path
) -> list[str]:
    lines = [
        f"## The second stage: {_k(budget)} steps × {FINAL_SEEDS} seeds against PPOSGD",
        "",
        "Two candidates, against PPOSGD's and the 0.2.0 defaults' "
        f"{_k(budget)}-step runs of {{doc}}`results` (`benchmarks/sweeps/ablation.yml`, groups `final_*`):",
        "",
        "- `kfac_critic_5+delta_0.01+log_std_damping`: the screen's candidate whose `train()` stays within 0.15 of",
        "  PPOSGD's (5 K-FAC steps for the critic per batch instead of the reference's 25, which cost 0.3–0.5 of",
        "  PPOSGD's `train()`), sb3_kfac 0.3.0's defaults;",
        "- `kfac_critic_5+delta_0.01`: the same with `log_std` preconditioned by its exact Fisher block, added after",
        "  the first candidate's runs: stepped by its damping, the policy's std fell to 0.1 within 225k steps on",
        "  HalfCheetah (PPOSGD's: 0.53), and the runs that stalled did so from there on",
        "  (`benchmarks/sweeps/diagnose_policy_std.yml`, one seed).",
        "",
        "The verdict, fixed before each candidate's runs: on each environment and measure, Welch's test against",
        "PPOSGD with Holm's correction over the table's comparisons; *ahead* or *behind* where it separates the",
        "two; else *not inferior* where Welch's one-sided test (at the Bonferroni level over the same",
        f"comparisons) puts the mean above {1 - MARGIN:.0%} of PPOSGD's ({1 + MARGIN:.0%} where PPOSGD's mean is",
        "negative), and *undecided* otherwise. The family is every comparison the table will hold (candidates ×",
        "3 environments × 2 measures: it grew from 6 to 12 with the second candidate, before its runs, which makes",
        "the first candidate's tests more conservative than on this page's first edition); one still short of its",
        f"seeds counts with p = 1. NI bound: the one-sided lower bound on mean − {1 - MARGIN:g} × PPOSGD's mean",
        f"({1 + MARGIN:g} × where negative), not inferior above 0.",
        "",
        "Between the two candidates, the defaults take the one whose mean AUC is higher on more of the three",
        "environments (a rule written down when 2 of the second candidate's 15 runs had finished).",
        "",
    ]
    if not any(algo == "ppokfac" for algo, _ in candidates):
        return lines + ["*(no second-stage runs yet)*", ""]
    table, shown = final_rows(settings, candidates, budget)
    if not shown:
        lines += ["*(no second-stage runs yet)*", ""]
    else:
        lines += table
        for env, rows in shown.items():
            name = f"final_{env.split('-')[0].lower()}.png"
            plot(env, rows, budget, figures / name)
            lines += [f"![{env}, {_k(budget)} steps](ablation/{name})", ""]
    lines += [
        "### Against the 0.2.0 defaults",
        "",
        "What changing the defaults changed: the candidate against PPOKFAC's 0.2.0 defaults (the report's settings),",
        "Welch's test with Holm's correction over this table's comparisons, fixed in advance as above.",
        "",
        *against_defaults_rows(settings, candidates, budget),
        "### ACKTR against the published ACKTR",
        "",
        "ACKTR (PPOKFAC's update with one epoch and A2C's loss) with the same changes, on the environments where",
        "the TD3 paper (Fujimoto et al. 2018, Table 1) gives the ACKTR of openai/baselines: there the maximum over",
        "the learning curve of the average over 10 seeds of evaluation returns, on the v1 environments. Ours: the",
        "mean return of the last 100 training episodes on v5, and the maximum of its mean over seeds; and, on the",
        "seeds whose group evaluates them (`final_acktr_evaluated`), the TD3 paper's own measure: the maximum over the",
        "evaluations of their mean over those seeds, 10 episodes of the deterministic policy every 10k steps (theirs:",
        "every 5k). A rough scale, not a test: the versions and the seeds differ.",
        "",
        "`kfac_critic_5+delta_0.01+damping_1` (group `screen_acktr_damping`, seeds 0–2): the actor's damping 1.0",
        "instead of 0.01, PPOKFAC's sixth round's choice, whose gain at 500k steps was largest on Reacher, where ACKTR",
        "is furthest below the published figure. ACKTR is judged at 1M steps, so its screen runs there.",
        "",
    ]
    return lines + acktr_rows(settings, candidates, budget)


def round_variants(sweep_file: Path, round_: Round) -> set[str]:
    """The changes of one round."""
    groups = yaml.safe_load(sweep_file.read_text())["groups"]
    return set(groups.get(round_.group, {}).get("variants", {}))


def _filled(line: str, facts: dict[str, str]) -> str:
    for name, value in facts.items():
        line = line.replace("{" + name + "}", value)
    return line


def round_section(
    settings: dict[tuple[str, str, str], Runs], budget: int, round_: Round, variants: set[str], figures: Path
) -> list[str]:
    """One round: each change against the round's baseline at ``budget`` steps, and the rule's outcome."""
    lines = [
        f"## The {round_.ordinal} round: {round_.title}, {_k(budget)} steps × 3 seeds",
        "",
        *(_filled(line, {"budget": _k(budget), **round_.facts(settings)}) for line in round_.intro),
        "",
    ]
    # the round's changes on its own seeds; the baseline (runs of an earlier stage) on every seed it has
    settings = {key: runs.only(round_.seeds) if key[1] in variants else runs for key, runs in settings.items()}
    ranking: dict[str, dict[str, float]] = {}
    for env in ENVS:
        rows, table = screen_rows(
            settings,
            env,
            budget,
            variants,
            (round_.baseline, round_.baseline_name),
            ("ΔAUC / PPOSGD's", relative_change),
            fixed_family=True,
        )
        lines += [f"### {env}", ""]
        if not rows:
            lines += [f"*({round_.baseline_name} or PPOSGD: fewer than 3 seeds here)*", ""]
            continue
        lines += table
        name = f"{round_.ordinal}_{env.split('-')[0].lower()}.png"
        plot(env, rows, budget, figures / name, baseline=round_.baseline)
        lines += [f"![{env}, the {round_.ordinal} round](ablation/{name})", ""]
        ref_auc, base_auc = (per_seed(r, budget, "auc").mean() for r in rows[:2])
        for runs in rows[2:]:
            ranking.setdefault(runs.variant, {})[env] = relative_change(
                per_seed(runs, budget, "auc").mean(), base_auc, ref_auc
            )
    complete = {v: float(np.mean(list(g.values()))) for v, g in ranking.items() if len(g) == len(ENVS)}
    lines += [f"### The {round_.ordinal} round's outcome", ""]
    if len(complete) < len(variants):
        waiting = sorted(variants - set(complete))
        return lines + [f"*(waiting for 3 seeds on every environment: {', '.join(waiting)})*", ""]
    lines += ["| variant | " + " | ".join(ENVS) + " | mean |", "|---|" + "---|" * (len(ENVS) + 1)]
    for variant, mean in sorted(complete.items(), key=lambda item: -item[1]):
        lines.append(f"| {variant} | " + " | ".join(f"{ranking[variant][e]:.2f}" for e in ENVS) + f" | {mean:.2f} |")
    best = max(complete, key=lambda v: complete[v])
    outcome = (
        f"By the rule, **{best}** goes on to the 1M-step, 5-seed stage."
        if complete[best] > 0
        else f"By the rule, no change goes on: none is ahead of the {round_.baseline_name} in the mean."
    )
    return lines + ["", outcome, ""]


def stage_section(
    settings: dict[tuple[str, str, str], Runs], stage: Stage, variants: set[str], budget: int, figures: Path
) -> list[str]:
    """A round's choice at ``budget`` steps × 5 seeds: against PPOSGD (the second stage's verdicts, a family of its
    own), against 0.4.0's defaults, and the rule between the two."""
    chosen = sorted(variants)
    ordinal = stage.after.ordinal
    lines = [
        f"## The {ordinal} round at {_k(budget)} steps × {FINAL_SEEDS} seeds",
        "",
        f"The {ordinal} round's choice ({', '.join(f'`{v}`' for v in chosen)}), {_k(budget)} steps × {FINAL_SEEDS} seeds on",
        f"each environment (`benchmarks/sweeps/ablation.yml`, group `{stage.group}`), against PPOSGD's and 0.4.0's",
        "defaults' runs of the second stage. Against PPOSGD, the second stage's verdicts, with Holm's correction over",
        "this stage's own comparisons (candidate × 3 environments × 2 measures). **The rule** (fixed before this",
        f"stage's runs, as {stage.rule_as}): PPOKFAC's default becomes the candidate if",
        "its mean AUC over 1M steps is above 0.4.0's defaults' on more of the three environments; otherwise 0.4.0's",
        "defaults stay.",
        "",
    ]
    candidates = {("ppokfac", v) for v in chosen}
    table, shown = final_rows(settings, candidates, budget, shown_baseline=DEFAULTS_0_4)
    if not shown:
        return lines + ["*(no runs of this stage yet)*", ""]
    lines += table
    for env, rows in shown.items():
        name = f"{stage.figures}_{env.split('-')[0].lower()}.png"
        plot(env, rows, budget, figures / name, baseline=DEFAULTS_0_4)
        lines += [f"![{env}, the {ordinal} round at {_k(budget)} steps](ablation/{name})", ""]
    lines += [
        "### Against 0.4.0's defaults",
        "",
        *against_defaults_rows(settings, candidates, budget, (DEFAULTS_0_4, "0.4.0 defaults")),
        "### The rule's outcome",
        "",
    ]
    for variant in chosen:
        found = {env: (settings.get(("ppokfac", variant, env)), settings.get((*DEFAULTS_0_4, env))) for env in ENVS}
        runs = {env: (mine, base) for env, (mine, base) in found.items() if mine is not None and base is not None}
        if len(runs) < len(ENVS) or any(r.n < FINAL_SEEDS for pair in runs.values() for r in pair):
            lines += [f"*(`{variant}`: waiting for {FINAL_SEEDS} seeds on every environment)*", ""]
            continue
        ahead = _ahead_on(runs, budget)
        chosen_default = variant if len(ahead) * 2 > len(ENVS) else DEFAULTS_0_4[1]
        lines += [
            f"`{variant}`'s mean AUC is above 0.4.0's defaults' on {len(ahead)} of {len(ENVS)} environments"
            f" ({', '.join(ahead) or 'none'}): by the rule, PPOKFAC's default is **`{chosen_default}`**.",
            "",
        ]
    return lines


def write_page(
    settings: dict[tuple[str, str, str], Runs],
    budget: int,
    out: Path,
    variants: set[str],
    final: dict[tuple[str, str, str], Runs] | None = None,
    candidates: set[tuple[str, str]] = frozenset(),  # type: ignore[assignment]
    rounds: Sequence[tuple[Round, set[str]]] = (),
    stages: Sequence[tuple[Stage, set[str]]] = (),
) -> None:
    figures = out.parent / "ablation"
    n_runs = sum(s.n for s in settings.values() if s.env in ENVS and s.variant in variants)
    lines = [
        "# Ablation: what closes PPOKFAC's gap to PPOSGD",
        "",
        "<!-- generated by `python benchmarks/ablation.py` from benchmarks/results/runs; do not edit by hand -->",
        "",
        "PPOKFAC with its 0.2.0 settings (the report's, with sb3_kfac's choices where the report is silent) learns",
        "more slowly than PPOSGD on MuJoCo ({doc}`results`). The report's code base (openai/baselines, branch",
        "`old_acktr_cont`) differs from ours exactly where the report is silent: its critic is a separate network",
        "fitted by its own K-FAC optimizer for 25 steps per batch, its trust region sums over the policy's",
        "variables only, `log_std` is preconditioned by the damping alone, its momentum follows the lr·(1−m)",
        "convention, its weight decay enters the damping only, and its GAE λ is 0.97. Each of these is a setting",
        "here ({doc}`ppokfac`, {doc}`kfac`), and this page measures what each does.",
        "",
        "## How it is judged",
        "",
        f"- **The screen**: {budget // 1000}k steps × 3 seeds on {', '.join(ENVS)}, one change at a time from the",
        "  0.2.0 defaults and in combination (`benchmarks/sweeps/ablation.yml`). The defaults and PPOSGD are the",
        f"  first {budget // 1000}k steps of the 1M-step runs of {{doc}}`results`, every seed they have.",
        "- **Measures**, from each run's curve (mean return of the last 100 training episodes): AUC, the mean of",
        f"  the curve over (0, T] every {GRID_STEP // 1000}k steps; R@T/2 and R@T, the curve at half the budget and",
        "  at its end.",
        "- **Tests**: each variant against the defaults, the difference of the means with Welch's 95% t interval,",
        "  and Welch's p-value corrected by Holm's method over the variants of one environment and measure.",
        "  At 3 seeds a screen ranks; it does not prove. A tie is no evidence of equality.",
        "- **The screen's rule** (fixed before its runs): *gap closed* = (AUC − AUC of the defaults) / (AUC of",
        "  PPOSGD − AUC of the defaults) per environment, 0 at the defaults and 1 at PPOSGD's level; the variants",
        "  with the largest mean over the environments go to the 1M-step, 5-seed stage against PPOSGD.",
        "",
        f"{n_runs} runs of the ablation's variants are in `benchmarks/results/runs` so far.",
        "",
    ]
    ranking: dict[str, dict[str, float]] = {}
    for env in ENVS:
        rows, table = screen_rows(settings, env, budget, variants)
        lines += [f"## {env}", ""]
        if not rows:
            lines += ["*(the defaults or PPOSGD have fewer than 3 seeds here)*", ""]
            continue
        lines += table
        plot(env, rows, budget, figures / f"{env.split('-')[0].lower()}.png")
        lines += [f"![{env}](ablation/{env.split('-')[0].lower()}.png)", ""]
        ref_auc, def_auc = (per_seed(r, budget, "auc").mean() for r in rows[:2])
        for runs in rows[2:]:
            ranking.setdefault(runs.variant, {})[env] = gap_closed(per_seed(runs, budget, "auc").mean(), def_auc, ref_auc)
    lines += ["## The screen's ranking", ""]
    complete = {v: g for v, g in ranking.items() if len(g) == len(ENVS)}
    if not complete:
        lines += ["*(no variant has 3 seeds on every environment yet)*", ""]
    else:
        lines += [
            "Gap closed on the AUC (0: the 0.2.0 defaults, 1: PPOSGD), for the variants with 3 seeds on every",
            "environment, best first. A ratio of means over 3 seeds: it ranks the variants for the next stage, it does",
            "not estimate an effect (the tables above give the intervals).",
            "",
            "| variant | " + " | ".join(ENVS) + " | mean |",
            "|---|" + "---|" * (len(ENVS) + 1),
        ]

        def mean_gap(item: tuple[str, dict[str, float]]) -> float:
            value = float(np.mean(list(item[1].values())))
            return -value if math.isfinite(value) else math.inf  # NaN (no gap to close somewhere) last

        for variant, gaps in sorted(complete.items(), key=mean_gap):
            lines.append(
                f"| {variant} | " + " | ".join(f"{gaps[e]:.2f}" for e in ENVS) + f" | {np.mean(list(gaps.values())):.2f} |"
            )
        lines.append("")
    started = {v for (algo, v, env) in settings if algo == "ppokfac" and v in variants and env in ENVS}
    partial = sorted(started - set(complete))
    if partial:
        lines += [f"Not ranked yet (fewer than 3 seeds on some environment): {', '.join(partial)}.", ""]
    lines += [
        "## Time in train()",
        "",
        "Seconds in `train()` over the first T steps, mean over seeds, as a fraction of PPOSGD's on the same",
        "environment. The runs of a sweep share the machine's two cores two at a time, PPOSGD's as well: the",
        "ratios are side by side in that sense, not a benchmark run ({doc}`benchmarks` has those).",
        "",
        "| setting | " + " | ".join(ENVS) + " |",
        "|---|" + "---|" * len(ENVS),
    ]
    names = sorted({v for (algo, v, env) in settings if algo == "ppokfac" and (v in variants or v == "default")})
    for variant in names:
        cells = []
        for env in ENVS:
            runs, reference = settings.get(("ppokfac", variant, env)), settings.get((*PPOSGD, env))
            mine = None if runs is None else train_time(runs, budget)
            theirs = None if reference is None else train_time(reference, budget)
            cells.append(f"{mine / theirs:.3f} ({runs.n})" if mine is not None and theirs and runs is not None else "—")
        name = "PPOKFAC 0.2.0 defaults" if variant == "default" else variant
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    if final is not None:
        lines += final_section(final, candidates, FINAL_BUDGET, figures)
    # a round's 1M-step stage follows the round, before the rounds built on its choice
    pending: dict[Round, list[str]] = {}
    for stage, chosen in stages:
        if chosen and final:
            pending.setdefault(stage.after, []).extend(stage_section(final, stage, chosen, FINAL_BUDGET, figures))
    for round_, changes in rounds:
        at = round_.budget or budget
        source = final if at == FINAL_BUDGET and final is not None else settings
        if changes:
            lines += round_section(source, at, round_, changes, figures)
        lines += pending.pop(round_, [])
    for section in pending.values():
        lines += section
    lines += [
        "## How to replicate",
        "",
        "```bash",
        'pip install torch==2.13.0 -e ".[benchmarks]"',
        "python benchmarks/sweep.py benchmarks/sweeps/report.yml --groups sample_complexity trust_region_radius  # baselines",
        "python benchmarks/sweep.py benchmarks/sweeps/ablation.yml   # resumable: finished runs are skipped",
        "python benchmarks/ablation.py",
        "```",
        "",
    ]
    out.write_text("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--out", type=Path, default=DOCS / "ablation.md")
    parser.add_argument("--budget", type=int, default=500_000, help="T: the steps each run is read up to")
    parser.add_argument("--sweep", type=Path, default=SWEEP, help="the sweep file whose variants are compared")
    args = parser.parse_args()
    settings = load(args.results, args.budget)
    final = load(args.results, FINAL_BUDGET)
    write_page(
        settings,
        args.budget,
        args.out,
        ablation_variants(args.sweep),
        final,
        final_settings(args.sweep),
        [(round_, round_variants(args.sweep, round_)) for round_ in ROUNDS],
        [(stage, stage_variants(args.sweep, stage)) for stage in STAGES],
    )
    print(f"wrote {args.out} from {sum(s.n for s in settings.values())} runs")


if __name__ == "__main__":
    main()
