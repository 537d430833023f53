"""The ablation's questions (docs/ablation.md): which runs answer each, and each round's rule and reasons.

Each round after the screen changes its baseline by a few settings and is a family of tests of its own; a round's
choice then runs at 1M steps × 5 seeds (its stage); ACKTR's defaults are chosen between two settings at a time.
What each round asks, why, and by which rule it decides is written here, fixed before the round's runs; the
tables that apply the rules are in ablation_tables.py, the page in ablation.py.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from curves import Runs, at, critic_and_std, fmt, kl_quartiles, measures, per_seed, return_curve, std_share
from judging import relative_change

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "runs"
DIAGNOSTICS = ROOT / "benchmarks" / "results" / "diagnostics"
CRITIC_FIT_RESULTS = ROOT / "benchmarks" / "results" / "critic_fit"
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
# 0.6.0's defaults: the seventh round's choice, chosen at 1M steps by the rule between stages
DEFAULTS_0_6 = ("ppokfac", "kfac_critic_5+delta_0.01+free_damping_0.2")
# the third round's choice at 1M steps x 5 seeds, against PPOSGD and 0.4.0's defaults, a family of its own
THIRD_ROUND_FINAL_GROUP = "final_over_0_4"
# the third round's choice, the fourth round's baseline
DELTA_0_02 = ("ppokfac", "kfac_critic_5+delta_0.02")
ACKTR_RULE_SEEDS = frozenset({0, 1, 2})


@dataclass(frozen=True)
class AcktrRule:
    """A rule between two of ACKTR's settings at 1M steps, fixed before the challenger's runs: ACKTR's default becomes
    the challenger if its mean AUC is higher than the incumbent's on more of the three environments.

    :param incumbent: the variant that stays ACKTR's default unless the rule says otherwise, or an earlier rule: the
        variant that rule takes (this rule waits for it)
    :param challenger: the variant tested against it
    :param between: what the two settings are, after "Between ACKTR's"; after an earlier rule, the challenger alone, after
        "Between ACKTR's setting by the rule above (its choice) and"
    :param before: whose runs the rule was written down before, after "written down before"
    :param challenger_name: the challenger, as the sentence that counts its environments names it
    """

    incumbent: str | AcktrRule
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
# log_std by its exact block (ACKTR's default 0.5.0-0.7.x) against stepped by its own damping 0.2 (the seventh round's
# first change)
ACKTR_LOG_STD_STEP = AcktrRule(
    "kfac_critic_5+delta_0.01",
    "kfac_critic_5+delta_0.01+free_damping_0.2",
    "`log_std` by its exact block and by its own damping 0.2",
    "the runs of the latter",
    "`log_std` by its own damping 0.2",
)
# the critic fitted by Adam with log_std by its own damping 0.2 (PPOKFAC's ninth round's choice) against the log_std rule's
ACKTR_ADAM_CRITIC = AcktrRule(
    ACKTR_LOG_STD_STEP,
    "adam_critic_5x512+delta_0.01+free_damping_0.2",
    "the critic fitted by Adam in 5 epochs of 512 at 3e-3 with `log_std` by its own damping 0.2",
    "the runs of the latter",
    "the critic fitted by Adam",
)
# the ACKTR code's settings, where sb3_kfac has them, against the Adam critic rule's choice
ACKTR_CODE = AcktrRule(
    ACKTR_ADAM_CRITIC,
    "acktr_code",
    "the ACKTR code's settings where sb3_kfac has them (`acktr_code`)",
    "the runs of the latter",
    "the ACKTR code's setting",
)
# the ACKTR code's momentum convention over the code rule's choice (ACKTR's 0.8.0 defaults)
ACKTR_DAMPENING = AcktrRule(
    ACKTR_CODE,
    "adam_critic_5x512+delta_0.01+free_damping_0.2+dampening_0.9",
    "the policy's momentum in the ACKTR code's lr·(1 − m) convention (`dampening` 0.9)",
    "the runs of the latter",
    "`dampening` 0.9",
)
ACKTR_RULES = (ACKTR_LOG_STD, ACKTR_LOG_STD_STEP, ACKTR_ADAM_CRITIC, ACKTR_CODE, ACKTR_DAMPENING)
# ACKTR's first updates, where its adaptive η is still far from the δ it will settle at
ACKTR_FIRST_UPDATES = 10


def acktr_first_updates(variant: str = ACKTR_ADAM_CRITIC.challenger, results: Path = RESULTS) -> str:
    """How far the first updates of one of ACKTR's settings go past its trust region, per environment (seeds 0-2):
    the range over seeds of the largest KL in the first ``ACKTR_FIRST_UPDATES`` updates that took a step and the
    smallest trust-region scale ν there, and
    on InvertedDoublePendulum the policy's std after them; "(no runs)" until every seed has a run.

    :param variant: the setting's variant
    :param results: the folder of its 1M-step runs
    """
    parts = []
    for env in PUBLISHED_ACKTR:
        largest, smallest_nu, std = [], [], []
        for seed in sorted(ACKTR_RULE_SEEDS):
            path = results / f"acktr__{env}__{variant}__{FINAL_BUDGET // 1000}k__s{seed}.csv"
            if not path.is_file():
                return "(no runs)"
            with open(path) as file:
                # an update that took no step has empty cells
                rows = [r for r in csv.DictReader(file) if r["kl"]][:ACKTR_FIRST_UPDATES]
            largest.append(max(float(r["kl"]) for r in rows))
            smallest_nu.append(min(float(r["trust_scale"]) for r in rows))
            std.append(float(rows[-1]["policy_std"]))
        part = f"{env.split('-')[0]} {min(largest):.2f}–{max(largest):.2f}, the smallest ν {min(smallest_nu):.2f}"
        if env == "InvertedDoublePendulum-v5":
            part += f", the std then {min(std):.2f}–{max(std):.2f}"
        parts.append(part)
    return "; ".join(parts)


# compared and hashed by identity: a round's train() ratios are a dict, and two rounds are never the same round
@dataclass(frozen=True, eq=False)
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
    :param train_time_bound: where the rule admits only changes whose ``train()`` takes at most this fraction of
        PPOSGD's; None: every change
    :param train_time_ratios: each change's ``train()`` as a fraction of PPOSGD's, as measured so far
    :param rivals: settings (of earlier rounds, on the same seeds) whose mean ΔAUC / |PPOSGD's AUC| against the same
        baseline a change must also exceed to go on; none: above 0 is enough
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
    train_time_bound: float | None = None
    train_time_ratios: dict[str, float] | None = None
    rivals: tuple[tuple[str, str], ...] = ()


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


# how the later rounds over 0.4.0's defaults are tested and decided, as the third round is
_RULE_AS_THE_THIRD_ROUND = (
    "Each is tested against the first {budget} steps of 0.4.0's 1M-step runs (every seed they have), a family of",
    "its own, as the third round. **The rule** (fixed before the round's runs): the change with the largest mean",
    "over the three environments of ΔAUC / |PPOSGD's AUC| goes on to the 1M-step, 5-seed stage, if that mean is",
    "above 0; otherwise none does.",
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


def _runs_of(settings: dict[tuple[str, str, str], Runs], of: tuple[tuple[str, str], ...], env: str) -> list[Runs] | None:
    """The runs on ``env`` of each (algorithm, variant) in ``of``, in its order; None where one has none."""
    found = [settings.get((*setting, env)) for setting in of]
    return None if any(r is None for r in found) else [r for r in found if r is not None]


def _hopper_early_and_late(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Hopper's mean returns at 250k and at 1M steps of δ 0.02 against 0.4.0's δ 0.01, which motivated annealing δ."""
    runs = _runs_of(settings, (DELTA_0_02, DEFAULTS_0_4), "Hopper-v5")
    if runs is None:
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
        *_RULE_AS_THE_THIRD_ROUND,
    ),
    facts=_damping_kl_split,
)


def _log_std_step_diagnosis(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """The critic's explained variance and the policy's std after 150k steps in the diagnoses of the critic and of
    log_std's step (one seed each)."""
    runs = {
        "pposgd": PPOSGD,
        "defaults": ("ppokfac", "default"),
        "free": ("ppokfac", "free_damping_0.2"),
        "critic25": ("ppokfac", "kfac_critic_25"),
        "adam": ("ppokfac", "adam_critic"),
    }
    return {
        f"{name}_{env.split('-')[0].lower()}": critic_and_std(DIAGNOSTICS / f"{algo}__{env}__{variant}__150k__s0.csv")
        for name, (algo, variant) in runs.items()
        for env in ("Hopper-v5", "Reacher-v5")
    }


SEVENTH_ROUND = Round(
    "screen_log_std_step",
    "seventh",
    DEFAULTS_0_4,
    "0.4.0 defaults",
    "log_std's step",
    (
        "Under its exact Fisher block (F = 2 per dimension) the policy's std falls far more slowly than under PPOSGD's",
        "Adam, and stepped by the damping alone (λ = 0.01, the report's code's: about 200 times as far) it falls",
        "too fast: `log_std_damping` led 0.4.0's defaults at 250k steps on all three environments and ended below",
        "them at 1M (the second stage). The diagnoses (one seed, 150k steps, `benchmarks/sweeps/diagnose_critic.yml`",
        "and `diagnose_log_std_step.yml`; the critic's median explained variance on each new batch, the std and the",
        "return at 150k) on Hopper: PPOSGD {pposgd_hopper}; 0.4.0's defaults {defaults_hopper}; log_std stepped by",
        "its own damping λ_f = 0.2 (`free_curvature: damping`, `free_damping: 0.2`, about 10 times as far as its",
        "exact block) {free_hopper}. On Reacher: PPOSGD {pposgd_reacher}; 0.4.0's defaults {defaults_reacher};",
        "λ_f = 0.2 {free_reacher}. A critic fitted harder raised the explained variance on Reacher but not the",
        "return, and its std fell more slowly: on Reacher, 25 K-FAC steps per batch {critic25_reacher}, Adam",
        "{adam_reacher}; on Hopper, 25 K-FAC steps {critic25_hopper}, Adam {adam_hopper}. The changes",
        "(`benchmarks/sweeps/ablation.yml`, group `screen_log_std_step`): log_std stepped by λ_f = 0.2 and by",
        "λ_f = 0.5 (about 4 times as far as its exact block), over 0.4.0's defaults.",
        "",
        *_RULE_AS_THE_THIRD_ROUND,
    ),
    facts=_log_std_step_diagnosis,
)


def _window_mean(runs: Runs, start: int, stop: int) -> str:
    """The mean over seeds of the mean return at every 10k steps from ``start`` to ``stop``, as the page prints it."""
    return fmt(float(np.mean([at(runs, step).mean() for step in range(start, stop + 1, 10_000)])))


def _slow_per_sample(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Where 0.6.0's defaults trail PPOSGD (100k-500k steps on Reacher and Hopper), the median KL per update there,
    and the report's batch-size runs (0.2.0's defaults, 1024 against 2048 steps per update) over 500k steps."""
    facts = {}
    for env in ("Reacher-v5", "Hopper-v5"):
        short = env.split("-")[0].lower()
        mine, sgd = settings.get((*DEFAULTS_0_6, env)), settings.get((*PPOSGD, env))
        kls = [None if r is None else kl_quartiles(r, 100_000, 500_000) for r in (mine, sgd)]
        if mine is None or sgd is None or kls[0] is None or kls[1] is None:
            facts[f"return_{short}"] = facts[f"kl_{short}"] = "(no runs)"
            continue
        facts[f"return_{short}"] = (
            f"{_window_mean(mine, 100_000, 500_000)} against PPOSGD's {_window_mean(sgd, 100_000, 500_000)}"
        )
        facts[f"kl_{short}"] = f"{kls[0][1]:.4f}, PPOSGD's {kls[1][1]:.4f}"
    for env in ("Hopper-v5", "HalfCheetah-v5"):
        short = env.split("-")[0].lower()
        found = [settings.get(("ppokfac", variant, env)) for variant in ("n_steps_1024", "default")]
        if found[0] is None or found[1] is None:
            facts[f"batch_{short}"] = "(no runs)"
            continue
        # on the seeds both have: the report's sweep ran 2048 steps per update on more seeds than 1024
        shared = set(found[0].seeds) & set(found[1].seeds)
        runs = [r.only(shared) for r in found]
        facts[f"batch_{short}"] = (
            " against ".join(f"{per_seed(r, 500_000, 'auc').mean():.0f}" for r in runs) + f", {len(shared)} seeds"
        )
    return facts


EIGHTH_ROUND = Round(
    "screen_over_0_6",
    "eighth",
    DEFAULTS_0_6,
    "0.6.0 defaults",
    "changes over 0.6.0's defaults",
    (
        "0.6.0's defaults (`kfac_critic_5+delta_0.01+free_damping_0.2`, the seventh round's choice) trail PPOSGD on",
        "Reacher and Hopper after their first 100k steps: the mean return over 100k–500k steps is {return_reacher} on",
        "Reacher and {return_hopper} on Hopper. There η is far from `KLAdaptiveLR`'s bounds and each update's KL is",
        "held at δ = 0.01 (median per update over 100k–500k: Reacher {kl_reacher}; Hopper {kl_hopper}): PPOKFAC moves",
        "its policy less per sample than PPOSGD. Two ways to move it further (`benchmarks/sweeps/ablation.yml`, group",
        "`screen_over_0_6`):",
        "",
        "- `kfac_critic_5+delta_0.01+free_damping_0.2+n_steps_1024`: an update every 1024 steps, twice the updates",
        "  per sample, each K-FAC step on the whole batch. With the report's settings (0.2.0's defaults,",
        "  `benchmarks/sweeps/report.yml`) 1024 steps per update had the larger mean AUC over the first 500k steps",
        "  than 2048 on Hopper ({batch_hopper}) and HalfCheetah ({batch_halfcheetah}). It takes twice the K-FAC",
        "  steps, the critic's too, per sample.",
        "- `kfac_critic_5+delta_0.02+free_damping_0.2`: δ 0.02 with `kl_clip` 0.02. Over 0.4.0's defaults (the third",
        "  round) it led at 500k steps and, at 1M, was ahead on Reacher only.",
        "",
        "Each is tested against the first {budget} steps of 0.6.0's defaults' 1M-step runs (the seventh round's stage,",
        "every seed they have), a family of its own. **The rule** (fixed before the round's runs): the change with the",
        "largest mean over the three environments of ΔAUC / |PPOSGD's AUC| goes on to a 1M-step, 5-seed stage, if",
        "that mean is above 0; otherwise none does.",
    ),
    facts=_slow_per_sample,
)


def _reacher_window(path: Path) -> tuple[float, float] | None:
    """A Reacher diagnosis run's mean return over 300k-400k steps and its critic's median explained variance on each
    new batch over 200k-400k (NaN where it recorded none); None without a run or a return in the window."""
    if not path.is_file():
        return None
    with open(path) as file:
        rows = [r for r in csv.DictReader(file) if 200_000 < int(r["timesteps"]) <= 400_000 and r["mean_return"]]
    timesteps, mean_returns = return_curve(rows)
    returns = mean_returns[timesteps > 300_000]
    if not returns.size:
        return None
    explained = [float(r["explained_variance"]) for r in rows if r.get("explained_variance") not in (None, "", "nan")]
    return float(np.mean(returns)), float(np.median(explained)) if explained else math.nan


def _critic_fit_proxy() -> dict[str, str]:
    """Each critic fit's explained variance of each new batch, from benchmarks/results/critic_fit/reacher_s0.md."""
    path = CRITIC_FIT_RESULTS / "reacher_s0.md"
    rows = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            if line.startswith("|") and len(cells) == 4 and cells[3].isdigit():
                rows[cells[0]] = cells[1]
    names = ("kfac_5", "kfac_25", "kfac_5x512", "adam_10x64", "adam_10x512_lr_2e-3", "adam_5x512_lr_3e-3")
    return {f"proxy_{name}": rows.get(name, "(not measured)") for name in names}


def _reacher_critic_diagnosis(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Reacher, seeds 0-1: the mean return over 300k-400k steps and the critic's median explained variance on each
    new batch over 200k-400k, for 0.6.0's defaults and PPOSGD (their 1M-step runs) and the diagnosis's critics."""
    sources = {
        "defaults": (RESULTS, *DEFAULTS_0_6, 1_000_000),
        "pposgd": (RESULTS, *PPOSGD, 1_000_000),
        "adam": (DIAGNOSTICS, "ppokfac", "adam_critic", 400_000),
        "adam_10x512": (DIAGNOSTICS, "ppokfac", "adam_critic_10x512_lr_2e-3", 400_000),
        "adam_5x512": (DIAGNOSTICS, "ppokfac", "adam_critic_5x512_lr_3e-3", 400_000),
        "epochs_10": (DIAGNOSTICS, "ppokfac", "n_epochs_10", 400_000),
    }
    facts = _critic_fit_proxy()
    for name, (folder, algo, variant, steps) in sources.items():
        windows = {
            seed: _reacher_window(folder / f"{algo}__Reacher-v5__{variant}__{steps // 1000}k__s{seed}.csv") for seed in (0, 1)
        }
        found = {seed: window for seed, window in windows.items() if window is not None}
        if not found:
            facts[f"reacher_{name}"] = "(no runs)"
            continue
        ev = [e for _, e in found.values() if math.isfinite(e)]
        notes = [f"EV {np.mean(ev):.3f}" if ev else "no EV recorded"]
        notes += [] if len(found) == 2 else [f"seed {next(iter(found))} only"]
        facts[f"reacher_{name}"] = f"{fmt(float(np.mean([r for r, _ in found.values()])))} ({'; '.join(notes)})"
    return facts


# the ninth round's changes: train() as a fraction of PPOSGD's, from benchmarks/bench_train_time.py with nothing else
# running (2026-12-18, two runs on a 2-core AMD EPYC VM: the larger ratio of the two; docs/benchmarks.md); a change
# not yet measured is not yet admitted by the round's rule
NINTH_ROUND_TRAIN_TIMES: dict[str, float] = {
    "adam_critic_10x512+delta_0.01+free_damping_0.2": 0.126,
    "adam_critic_5x512+delta_0.01+free_damping_0.2": 0.080,
}


def _train_times_text(ratios: dict[str, float]) -> str:
    if not ratios:
        return "not measured yet"
    return "; ".join(f"`{variant}` {ratio:.3f}" for variant, ratio in sorted(ratios.items()))


def _with_train_times(
    facts: Callable[[dict[tuple[str, str, str], Runs]], dict[str, str]], ratios: dict[str, float]
) -> Callable[[dict[tuple[str, str, str], Runs]], dict[str, str]]:
    """A round's facts with ``{train_times}``: each change's measured ``train()`` ratio, as its rule reads them."""
    return lambda settings: {**facts(settings), "train_times": _train_times_text(ratios)}


NINTH_ROUND = Round(
    "screen_adam_critic",
    "ninth",
    DEFAULTS_0_6,
    "0.6.0 defaults",
    "the critic fitted by Adam",
    (
        "Every K-FAC setting of the ablation ends its 1M steps on Reacher between −5.0 and −6.7 (mean over 900k–1M),",
        "PPOSGD at −4.1, and the gap opens after 200k steps, where the policy's std is already below 0.06: the mean",
        "policy stops short. A diagnosis (`benchmarks/sweeps/diagnose_reacher_ceiling.yml`, Reacher-v5, seeds 0–1,",
        "400k steps; the mean return over 300k–400k and the critic's median explained variance of each new batch over",
        "200k–400k): 0.6.0's defaults {reacher_defaults}; PPOSGD {reacher_pposgd}; the critic fitted by Adam as",
        "PPOSGD fits its own, 10 epochs of 64 at 3e-4, {reacher_adam}; by Adam in 10 epochs of 512 at 2e-3",
        "{reacher_adam_10x512}; in 5 epochs of 512 at 3e-3 {reacher_adam_5x512}; 10 K-FAC epochs of the actor instead",
        "of 2 {reacher_epochs_10}. Apart from the policy (`benchmarks/critic_fit.py`: a fresh critic fitted along the",
        "rollouts of a 300k-step run of 0.6.0's defaults, seed 0; the median explained variance of each new batch over",
        "the last two thirds): 0.6.0's 5 whole-batch K-FAC steps {proxy_kfac_5}; 25 of them, the ACKTR code's count,",
        "{proxy_kfac_25}; 5 epochs of 4 K-FAC steps on 512 {proxy_kfac_5x512}; Adam 10 × 64 {proxy_adam_10x64};",
        "10 × 512 at 2e-3 {proxy_adam_10x512_lr_2e-3}; 5 × 512 at 3e-3 {proxy_adam_5x512_lr_3e-3}. Adam's critic as",
        "PPOSGD fits it costs 0.6–0.9 of PPOSGD's `train()` (the screen's `adam_critic+delta_0.01+log_std_damping`),",
        "above the issue's bound of 0.15. The changes (`benchmarks/sweeps/ablation.yml`, group `screen_adam_critic`),",
        "over 0.6.0's defaults: the critic fitted by Adam in 10 epochs of 512 at 2e-3, and in 5 epochs of 512 at 3e-3.",
        "",
        "Each is tested against the first {budget} steps of 0.6.0's defaults' 1M-step runs (the seventh round's stage,",
        "every seed they have), a family of its own. **The rule** (fixed before the round's runs): of the changes whose",
        "`train()` takes at most 0.15 of PPOSGD's (`benchmarks/bench_train_time.py` on Hopper-v5, nothing else running:",
        "{train_times}), the one with the largest mean over the three environments of ΔAUC / |PPOSGD's AUC| goes on to",
        "a 1M-step, 5-seed stage, if that mean is above 0; otherwise none does.",
    ),
    facts=_with_train_times(_reacher_critic_diagnosis, NINTH_ROUND_TRAIN_TIMES),
    train_time_bound=0.15,
    train_time_ratios=NINTH_ROUND_TRAIN_TIMES,
)
# the eighth and ninth rounds' choices, each over 0.6.0's defaults: the tenth round puts them together
EIGHTH_CHOICE = ("ppokfac", "kfac_critic_5+delta_0.02+free_damping_0.2")
NINTH_CHOICE = ("ppokfac", "adam_critic_5x512+delta_0.01+free_damping_0.2")


def _two_choices(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """ΔAUC / |PPOSGD's AUC| over 500k steps against 0.6.0's defaults of the eighth and ninth rounds' choices, per
    environment, on the rounds' seeds, as their outcome tables have it."""
    facts = {}
    for key, setting, round_ in (("eighth", EIGHTH_CHOICE, EIGHTH_ROUND), ("ninth", NINTH_CHOICE, NINTH_ROUND)):
        cells = []
        for env in ENVS:
            found = [settings.get((*s, env)) for s in (setting, DEFAULTS_0_6, PPOSGD)]
            if any(r is None for r in found) or found[0].only(round_.seeds).n < MIN_SEEDS:
                cells = []
                break
            choice = found[0].only(round_.seeds)
            mine, base, sgd = (per_seed(r, 500_000, "auc").mean() for r in (choice, *found[1:]))
            cells.append(f"{env.split('-')[0]} {relative_change(mine, base, sgd):.2f}")
        facts[key] = ", ".join(cells) if cells else "(no runs)"
    return facts


# the tenth round's change: the ninth round's critic fit does the same work at δ 0.02 (δ sets the step's length, not its
# cost), so its train() is the ninth round's measurement of that fit
TENTH_ROUND_TRAIN_TIMES: dict[str, float] = {
    "adam_critic_5x512+delta_0.02+free_damping_0.2": NINTH_ROUND_TRAIN_TIMES[NINTH_CHOICE[1]],
}

TENTH_ROUND = Round(
    "screen_combined_0_6",
    "tenth",
    DEFAULTS_0_6,
    "0.6.0 defaults",
    "the eighth and ninth rounds' choices together",
    (
        "The eighth round's choice (`kfac_critic_5+delta_0.02+free_damping_0.2`, δ 0.02 with `kl_clip` 0.02) and the",
        "ninth's (`adam_critic_5x512+delta_0.01+free_damping_0.2`, the critic fitted by Adam in 5 epochs of 512 at",
        "3e-3) lead 0.6.0's defaults in different places: the critic by Adam more on Reacher, where δ 0.02 leads least,",
        "and δ 0.02 more on Hopper and HalfCheetah. ΔAUC / |PPOSGD's AUC| over 500k steps: δ 0.02 {eighth}; the critic",
        "by Adam {ninth}. δ sets how far the policy moves per update, the critic's fit how well the advantages are",
        "estimated, so the two may add up. The change (`benchmarks/sweeps/ablation.yml`, group",
        "`screen_combined_0_6`): both together, `adam_critic_5x512+delta_0.02+free_damping_0.2`.",
        "",
        "It is tested against the first {budget} steps of 0.6.0's defaults' 1M-step runs (the seventh round's stage,",
        "every seed they have), a family of its own. **The rule** (fixed before the round's runs): the change goes on to",
        "a 1M-step, 5-seed stage if its `train()` takes at most 0.15 of PPOSGD's ({train_times}: the ninth round's",
        "measurement of its critic fit, since δ changes the step's length, not its work) and its mean over the three",
        "environments of ΔAUC / |PPOSGD's AUC| is above 0 and above each of the two choices' own (on their rounds'",
        "seeds); otherwise it does not, and the two choices' stages decide.",
    ),
    facts=_with_train_times(_two_choices, TENTH_ROUND_TRAIN_TIMES),
    train_time_bound=0.15,
    train_time_ratios=TENTH_ROUND_TRAIN_TIMES,
    rivals=(EIGHTH_CHOICE, NINTH_CHOICE),
)


def _kl_overshoot(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """How far the eighth round's choice's updates go past its δ 0.02 over the first 500k steps, per environment and
    pooled over seeds: the share of updates whose KL is above 5δ, and the largest KL; PPOSGD's largest beside it."""
    facts = {}
    for env in ENVS:
        short = env.split("-")[0].lower()
        mine, sgd = settings.get((*EIGHTH_CHOICE, env)), settings.get((*PPOSGD, env))
        if mine is None or sgd is None:
            facts[f"overshoot_{short}"] = "(no runs)"
            continue
        pooled = [np.concatenate([kl[t <= 500_000] for t, kl in r.kls] or [np.array([])]) for r in (mine, sgd)]
        pooled = [p[np.isfinite(p)] for p in pooled]
        if not len(pooled[0]) or not len(pooled[1]):
            facts[f"overshoot_{short}"] = "(no KL recorded)"
            continue
        facts[f"overshoot_{short}"] = (
            f"{np.mean(pooled[0] > 5 * 0.02):.1%} above 5δ, the largest {pooled[0].max():.2f} "
            f"(PPOSGD's largest {pooled[1].max():.3f})"
        )
    return facts


ELEVENTH_ROUND = Round(
    "screen_dampening_0_6",
    "eleventh",
    DEFAULTS_0_6,
    "0.6.0 defaults",
    "the momentum convention of the ACKTR code, at δ 0.02",
    (
        "The trust region's ν = min(1, √(`kl_clip` / (η² Σ⟨V, ∇⟩))) bounds the step η·ν·V, but PPOKFAC's momentum is",
        "heavy-ball (`dampening` 0): the buffer sums the past steps, and in the steady state the step is η·ν·V / (1 − m),",
        "ten times what ν was computed for at m = 0.9. The ACKTR code applies its update with lr·(1 − m) instead",
        "(`dampening` = m here), so that its `kl_clip` bounds the step it takes. The eighth round's choice",
        "(`kfac_critic_5+delta_0.02+free_damping_0.2`, δ and `kl_clip` 0.02) overshoots on MuJoCo (every seed's first 500k",
        "steps): Reacher {overshoot_reacher}; Hopper {overshoot_hopper}; HalfCheetah {overshoot_halfcheetah}.",
        "On InvertedPendulum-v5 at the learning tests' settings (`benchmarks/results/trust_region/inverted_pendulum.md`)",
        "its seed 0 collapses to a return of 2.8 after one such update, and with `dampening` 0.9 none of its seeds",
        "passes a KL of 0.21 (returns 310/304/324). The change (`benchmarks/sweeps/ablation.yml`, group",
        "`screen_dampening_0_6`): the eighth round's choice with `dampening` 0.9,",
        "`kfac_critic_5+delta_0.02+free_damping_0.2+dampening_0.9`. `KLAdaptiveLR` adapts η to the measured KL, so the",
        "mean step stays near δ; what changes is whether `kl_clip` bounds the single update.",
        "",
        "It is tested against the first {budget} steps of 0.6.0's defaults' 1M-step runs (the seventh round's stage,",
        "every seed they have), a family of its own. **The rule** (fixed before the round's runs): the change goes on to",
        "a 1M-step, 5-seed stage if its mean over the three environments of ΔAUC / |PPOSGD's AUC| is above 0 and above",
        "the eighth round's choice's own (on its round's seeds); otherwise it does not. The damping changes the step's",
        "length, not its work: no bound on `train()` is needed.",
    ),
    facts=_kl_overshoot,
    rivals=(EIGHTH_CHOICE,),
)
# 0.7.0's defaults: the ninth round's choice, chosen at 1M steps by the rule between stages over 0.6.0's
DEFAULTS_0_7 = NINTH_CHOICE


def _hopper_late_gap(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Hopper at 1M steps, seeds 0-4 (the ninth round's stage and the second stage's PPOSGD): the mean AUC and return at
    1M of 0.7.0's defaults against PPOSGD's, and the range over seeds of the median of the defaults' critic's explained
    variance on each new batch over 500k-1M."""
    read: dict[tuple[str, str], list[dict[str, float]]] = {}
    spread = []
    for algo, variant in (DEFAULTS_0_7, PPOSGD):
        for seed in range(FINAL_SEEDS):
            path = RESULTS / f"{algo}__Hopper-v5__{variant}__{FINAL_BUDGET // 1000}k__s{seed}.csv"
            if not path.is_file():
                return {key: "(no runs)" for key in ("hopper_auc", "hopper_end", "hopper_ev")}
            with open(path) as file:
                rows = list(csv.DictReader(file))
            read.setdefault((algo, variant), []).append(measures(return_curve(rows), FINAL_BUDGET))
            if (algo, variant) == DEFAULTS_0_7:
                late = [float(r["explained_variance"]) for r in rows if float(r["timesteps"]) > FINAL_BUDGET / 2]
                spread.append(float(np.median(late)))

    def mean(setting: tuple[str, str], measure: str) -> str:
        return fmt(float(np.mean([m[measure] for m in read[setting]])))

    return {
        "hopper_auc": f"{mean(DEFAULTS_0_7, 'auc')} against PPOSGD's {mean(PPOSGD, 'auc')}",
        "hopper_end": f"{mean(DEFAULTS_0_7, 'end')} against {mean(PPOSGD, 'end')}",
        "hopper_ev": f"{min(spread):.2f}–{max(spread):.2f}",
    }


TWELFTH_ROUND = Round(
    "screen_gae_lambda_0_7",
    "twelfth",
    DEFAULTS_0_7,
    "0.7.0 defaults",
    "GAE's λ 0.97 over 0.7.0's defaults",
    (
        "0.7.0's defaults (`adam_critic_5x512+delta_0.01+free_damping_0.2`) trail PPOSGD most on Hopper, and late: at 1M",
        'steps × 5 seeds their AUC is {hopper_auc} and their return at 1M {hopper_end} ("The ninth round at 1M steps',
        "× 5 seeds\"), while the medians over 500k–1M of their critic's explained variance on each new batch are",
        "{hopper_ev} (one per seed). GAE's λ sets how far the advantages look past the critic: the ACKTR code uses 0.97,",
        "PPOKFAC and PPOSGD use SB3's 0.95. The change",
        "(`benchmarks/sweeps/ablation.yml`, group `screen_gae_lambda_0_7`): `gae_lambda` 0.97 over 0.7.0's defaults,",
        "`adam_critic_5x512+delta_0.01+free_damping_0.2+gae_lambda_0.97`.",
        "",
        "It is tested against the first {budget} steps of 0.7.0's defaults' 1M-step runs (the ninth round's stage, every",
        "seed they have), a family of its own. **The rule** (fixed before the round's runs): the change goes on to a",
        "1M-step, 5-seed stage if its mean over the three environments of ΔAUC / |PPOSGD's AUC| is above 0; otherwise it",
        "does not. λ changes the advantages, not the work: no bound on `train()` is needed.",
    ),
    facts=_hopper_late_gap,
)
# 0.8.0's defaults: the twelfth round's choice, chosen at 1M steps by the rule between the stages over 0.7.0's
DEFAULTS_0_8 = ("ppokfac", "adam_critic_5x512+delta_0.01+free_damping_0.2+gae_lambda_0.97")


def _late_gap_0_8(settings: dict[tuple[str, str, str], Runs]) -> dict[str, str]:
    """Hopper's and Reacher's mean returns at 500k and at 1M steps of 0.8.0's defaults against PPOSGD's (1M-step runs,
    every seed they have), where the defaults trail late."""
    facts = {}
    for env, name in (("Hopper-v5", "hopper"), ("Reacher-v5", "reacher")):
        runs = _runs_of(settings, (DEFAULTS_0_8, PPOSGD), env)
        if runs is None:
            return {key: "(no runs)" for key in ("hopper", "reacher")}
        facts[name] = "; ".join(
            f"R@{label} " + " against ".join(fmt(float(at(r, step).mean())) for r in runs)
            for step, label in ((500_000, "500k"), (FINAL_BUDGET, "1M"))
        )
    return facts


THIRTEENTH_ROUND = Round(
    "screen_annealed_delta_0_8",
    "thirteenth",
    DEFAULTS_0_8,
    "0.8.0 defaults",
    "the trust region annealed over the run, over 0.8.0's defaults",
    (
        "0.8.0's defaults (`adam_critic_5x512+delta_0.01+free_damping_0.2+gae_lambda_0.97`) end the run behind PPOSGD in",
        "the mean on Hopper ({hopper}, PPOKFAC against PPOSGD) and Reacher ({reacher}). PPOSGD anneals its learning rate",
        "linearly to 0 over the run (`lin_3e-4`); PPOKFAC holds each update's KL near a constant δ to the end. The fifth",
        "round set out to test an annealed δ over 0.4.0's defaults and was not run: the rounds after it changed the",
        "defaults it was set against. The change (`benchmarks/sweeps/ablation.yml`, group `screen_annealed_delta_0_8`):",
        "δ annealed linearly from 0.02 to 0 over the run (`KLAdaptiveLR`'s `delta: lin_0.02`: on average the defaults'",
        "0.01), with `kl_clip` at the defaults' 0.01, so that no K-FAC step is longer than the defaults' allow early in",
        "the run, `adam_critic_5x512+delta_lin_0.02+free_damping_0.2+gae_lambda_0.97`. An annealed δ depends on the",
        "run's length, so this round runs at 1M steps, not at the screen's 500k.",
        "",
        "It is tested against 0.8.0's defaults' 1M-step runs (the twelfth round's stage, every seed they have), a family",
        "of its own. **The rule** (fixed before the round's runs): the change goes on to seeds 3 and 4 (the 1M-step,",
        "5-seed stage) if its mean over the three environments of ΔAUC / |PPOSGD's AUC| is above 0; otherwise it does",
        "not. δ changes the steps' length, not their work: no bound on `train()` is needed.",
    ),
    facts=_late_gap_0_8,
    budget=FINAL_BUDGET,
)
ROUNDS = (
    THIRD_ROUND,
    FOURTH_ROUND,
    FIFTH_ROUND,
    SIXTH_ROUND,
    SEVENTH_ROUND,
    EIGHTH_ROUND,
    NINTH_ROUND,
    TENTH_ROUND,
    ELEVENTH_ROUND,
    TWELFTH_ROUND,
    THIRTEENTH_ROUND,
)


@dataclass(frozen=True)
class Incumbent:
    """PPOKFAC's defaults that the 1M-step stages of the rounds built on them are set against, and the rule between
    those stages.

    :param setting: (algorithm, variant) of its runs
    :param name: its name in prose, "0.4.0's defaults"
    :param label: its name in a table's header, "0.4.0 defaults"
    :param compared_with: whose runs a stage reads beside its own, after "against"
    :param heading: the heading of the section that applies the rule between its stages
    :param between_stages: that section's paragraph: the rule between its stages, fixed before their runs
    :param unfit: (candidate, why) of candidates that cannot be a default whatever their runs say (a default must pass
        tests/test_learning.py at thresholds set from its seeds); the rule between stages passes over them
    """

    setting: tuple[str, str]
    name: str
    label: str
    compared_with: str
    heading: str
    between_stages: tuple[str, ...]
    unfit: tuple[tuple[str, str], ...] = ()


INCUMBENT_0_4 = Incumbent(
    DEFAULTS_0_4,
    "0.4.0's defaults",
    "0.4.0 defaults",
    "PPOSGD's and 0.4.0's defaults' runs of the second stage",
    "## PPOKFAC's default, from the stages",
    (
        "Each stage's rule sets its candidate against 0.4.0's defaults alone. **The rule between stages** (fixed on",
        "2026-12-17, when the sixth round's stage had its Hopper runs and 3 seeds of HalfCheetah, and before its Reacher",
        "runs and the seventh round's stage): if the candidates of more than one stage win their rules, PPOKFAC's default",
        "becomes the one with the largest mean over the three environments of ΔAUC / |PPOSGD's AUC| over 1M steps",
        "against 0.4.0's defaults, the measure each round ranks by (PPOSGD's runs: the second stage's, 5 seeds; a tie:",
        "the earlier stage's).",
    ),
)
INCUMBENT_0_6 = Incumbent(
    DEFAULTS_0_6,
    "0.6.0's defaults",
    "0.6.0 defaults",
    "PPOSGD's runs of the second stage and 0.6.0's defaults' of the seventh round's stage",
    "## PPOKFAC's default over 0.6.0's, from the stages",
    (
        "Each stage over 0.6.0's defaults sets its candidate against 0.6.0's defaults alone (their 1M-step runs: the",
        "seventh round's stage, 5 seeds). **The rule between these stages** (fixed on 2026-12-18, before any of them",
        "had runs): if the candidates of more than one stage win their rules, PPOKFAC's default becomes the one with the",
        "largest mean over the three environments of ΔAUC / |PPOSGD's AUC| over 1M steps against 0.6.0's defaults",
        "(PPOSGD's runs: the second stage's, 5 seeds; a tie: the earlier stage's).",
    ),
    unfit=(
        (
            "kfac_critic_5+delta_0.02+free_damping_0.2",
            "on InvertedPendulum-v5 at the learning tests' settings (tests/test_learning.py's threshold case, seeds 0-2)"
            " its seed 0 ends at a return of 2.8, below random play's 8, after one update whose KL reached 5.8"
            " (`benchmarks/results/trust_region/inverted_pendulum.md`): no threshold set from its seeds would test that"
            " it learns. Written down on 2026-12-22, after this stage's runs; the learning tests have been a condition"
            " of every default since 0.5.0",
        ),
    ),
)

INCUMBENT_0_7 = Incumbent(
    DEFAULTS_0_7,
    "0.7.0's defaults",
    "0.7.0 defaults",
    "PPOSGD's runs of the second stage and 0.7.0's defaults' of the ninth round's stage",
    "## PPOKFAC's default over 0.7.0's, from the stages",
    (
        "Each stage over 0.7.0's defaults sets its candidate against 0.7.0's defaults alone (their 1M-step runs: the",
        "ninth round's stage, 5 seeds). **The rule between these stages** (fixed on 2026-12-22, before any of them had",
        "runs): if the candidates of more than one stage win their rules, PPOKFAC's default becomes the one with the",
        "largest mean over the three environments of ΔAUC / |PPOSGD's AUC| over 1M steps against 0.7.0's defaults",
        "(PPOSGD's runs: the second stage's, 5 seeds; a tie: the earlier stage's), of those that can be a default (they",
        "pass tests/test_learning.py at thresholds set from their seeds).",
    ),
)

INCUMBENT_0_8 = Incumbent(
    DEFAULTS_0_8,
    "0.8.0's defaults",
    "0.8.0 defaults",
    "PPOSGD's runs of the second stage and 0.8.0's defaults' of the twelfth round's stage",
    "## PPOKFAC's default over 0.8.0's, from the stages",
    (
        "Each stage over 0.8.0's defaults sets its candidate against 0.8.0's defaults alone (their 1M-step runs: the",
        "twelfth round's stage, 5 seeds). **The rule between these stages** (fixed on 2026-12-22, before the thirteenth",
        "round's outcome was read and before any stage's seeds 3 and 4 had runs): if the candidates of more than one stage",
        "win their rules, PPOKFAC's default becomes the one with the largest mean over the three environments of ΔAUC /",
        "|PPOSGD's AUC| over 1M steps against 0.8.0's defaults (PPOSGD's runs: the second stage's, 5 seeds; a tie: the",
        "earlier stage's), of those that can be a default (they pass tests/test_learning.py at thresholds set from their",
        "seeds).",
    ),
)


@dataclass(frozen=True)
class Stage:
    """A round's choice at 1M steps × 5 seeds: against PPOSGD (the second stage's verdicts, a family of its own),
    against the defaults the round built on, and the rule between the two.

    :param group: the sweep group that holds the stage's runs
    :param after: the round whose choice it runs; the stage's section follows that round's
    :param figures: the prefix of its figures' names
    :param rule_as: the rule it follows, in "(fixed before this stage's runs, as ...)"
    :param incumbent: the defaults its rule sets the choice against
    """

    group: str
    after: Round
    figures: str
    rule_as: str
    incumbent: Incumbent = INCUMBENT_0_4


THIRD_STAGE = Stage(THIRD_ROUND_FINAL_GROUP, THIRD_ROUND, "over_0_4", "the one between ACKTR's two `log_std` settings")
FOURTH_STAGE = Stage("final_over_delta_0_02", FOURTH_ROUND, "over_delta_0_02", "the third round's 1M stage")
SIXTH_STAGE = Stage("final_damping", SIXTH_ROUND, "damping", "the third round's 1M stage")
SEVENTH_STAGE = Stage("final_log_std_step", SEVENTH_ROUND, "log_std_step", "the third round's 1M stage")
# their groups join ablation.yml with the change their round's rule picks, if any
EIGHTH_STAGE = Stage("final_over_0_6", EIGHTH_ROUND, "over_0_6", "the third round's 1M stage", INCUMBENT_0_6)
NINTH_STAGE = Stage("final_adam_critic", NINTH_ROUND, "adam_critic", "the third round's 1M stage", INCUMBENT_0_6)
TENTH_STAGE = Stage("final_combined_0_6", TENTH_ROUND, "combined_0_6", "the third round's 1M stage", INCUMBENT_0_6)
ELEVENTH_STAGE = Stage("final_dampening_0_6", ELEVENTH_ROUND, "dampening_0_6", "the third round's 1M stage", INCUMBENT_0_6)
TWELFTH_STAGE = Stage("final_gae_lambda_0_7", TWELFTH_ROUND, "gae_lambda_0_7", "the third round's 1M stage", INCUMBENT_0_7)
# the thirteenth round runs at 1M steps: its stage adds seeds 3 and 4 to the round's runs (the same runs' names)
THIRTEENTH_STAGE = Stage(
    "final_annealed_delta_0_8", THIRTEENTH_ROUND, "annealed_delta_0_8", "the third round's 1M stage", INCUMBENT_0_8
)
STAGES = (
    THIRD_STAGE,
    FOURTH_STAGE,
    SIXTH_STAGE,
    SEVENTH_STAGE,
    EIGHTH_STAGE,
    NINTH_STAGE,
    TENTH_STAGE,
    ELEVENTH_STAGE,
    TWELFTH_STAGE,
    THIRTEENTH_STAGE,
)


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


def round_variants(sweep_file: Path, round_: Round) -> set[str]:
    """The changes of one round."""
    groups = yaml.safe_load(sweep_file.read_text())["groups"]
    return set(groups.get(round_.group, {}).get("variants", {}))
