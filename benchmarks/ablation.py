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

What each later round asks and its rule are in ablation_rounds.py; the tables and ACKTR's rules in
ablation_tables.py; this file writes the page.

    python benchmarks/ablation.py          # reads benchmarks/results/runs, writes docs/ablation.md + docs/ablation/*.png
"""

from __future__ import annotations

import argparse
import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from ablation_rounds import (  # noqa: E402
    ACKTR_FIRST_UPDATES,
    DEFAULTS,
    DOCS,
    ENVS,
    FINAL_BUDGET,
    FINAL_SEEDS,
    MARGIN,
    MIN_SEEDS,
    PPOSGD,
    RESULTS,
    ROUNDS,
    STAGES,
    SWEEP,
    Incumbent,
    Round,
    Stage,
    ablation_variants,
    acktr_first_updates,
    final_settings,
    round_variants,
    stage_variants,
)
from ablation_tables import (  # noqa: E402
    acktr_rows,
    against_defaults_rows,
    ahead_on,
    final_rows,
    ksteps,
    label,
    screen_rows,
)
from curves import GRID_STEP, Runs, grid, load, per_seed, train_time  # noqa: E402
from judging import gap_closed, relative_change  # noqa: E402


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


def final_section(
    settings: dict[tuple[str, str, str], Runs], candidates: set[tuple[str, str]], budget: int, figures: Path
) -> list[str]:
    lines = [
        f"## The second stage: {ksteps(budget)} steps × {FINAL_SEEDS} seeds against PPOSGD",
        "",
        "Two candidates, against PPOSGD's and the 0.2.0 defaults' "
        f"{ksteps(budget)}-step runs of {{doc}}`results` (`benchmarks/sweeps/ablation.yml`, groups `final_*`):",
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
            lines += [f"![{env}, {ksteps(budget)} steps](ablation/{name})", ""]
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
        "`kfac_critic_5+delta_0.01+free_damping_0.2` (group `screen_acktr_log_std_step`, seeds 0–2): `log_std`",
        "stepped by its own damping 0.2, about 10 times as far as its exact block and a twentieth of the damping",
        "alone's step, the seventh round's first change. ACKTR takes one step per batch, so under its exact block its",
        "std falls more slowly still than PPOKFAC's. ACKTR is judged at 1M steps, so its screen runs there.",
        "",
        "`acktr_code` (group `screen_acktr_code`, seeds 0–2, evaluated): the ACKTR code's settings where sb3_kfac has",
        "them: its critic fitted apart by 25 whole-batch K-FAC steps at 1e-3, δ 0.002, the policy's momentum in the",
        "lr·(1 − m) convention (`dampening` 0.9), its weight decay in the damping, `log_std` stepped by the damping",
        "alone, GAE λ 0.97, rewards not scaled, and the previous observation beside the observation (zero at a reset).",
        "Not settings here: its critic's own inputs (the step index, the action's mean and std) and ELU units, its",
        "Monte-Carlo value targets and its cold start. Whether ACKTR configured as the code that produced the",
        "published figures reaches them.",
        "",
        "`adam_critic_5x512+delta_0.01+free_damping_0.2+dampening_0.9` (group `screen_acktr_dampening`, seeds 0–2): the",
        "setting the rules take, with the policy's momentum in the ACKTR code's lr·(1 − m) convention. ACKTR's η starts",
        "at 0.03 and is multiplied by 1.5 while an update's KL is below δ/2; with heavy-ball momentum (`dampening` 0) the",
        "buffer adds earlier directions that the trust region's ν never saw, and the running factors' curvature lags",
        f"the policy's. The largest KL over the first {ACKTR_FIRST_UPDATES} updates of the setting the rules take",
        f"(`dampening` 0, δ 0.01; range over seeds 0–2): {acktr_first_updates()}. On InvertedDoublePendulum, seed 0",
        "(`benchmarks/results/trust_region/acktr_first_updates.md`), the measured KL is 6–2·10⁴ times the KL the trust",
        "region predicted for the step's new direction; without momentum 5–510 times, and there the exact Fisher's",
        "quadratic form of the update is within a factor 1.1 of the measured KL from the fifth update on: the",
        "curvature model, not the step's length, is off. With `dampening` 0.9 the buffer's steady-state step is the one",
        "`kl_clip` bounds, and a step is a tenth as long at the same η.",
        "",
    ]
    return lines + acktr_rows(settings, candidates, budget)


def _filled(line: str, facts: dict[str, str]) -> str:
    for name, value in facts.items():
        line = line.replace("{" + name + "}", value)
    return line


def round_section(
    settings: dict[tuple[str, str, str], Runs], budget: int, round_: Round, variants: set[str], figures: Path
) -> list[str]:
    """One round: each change against the round's baseline at ``budget`` steps, and the rule's outcome."""
    lines = [
        f"## The {round_.ordinal} round: {round_.title}, {ksteps(budget)} steps × 3 seeds",
        "",
        *(_filled(line, {"budget": ksteps(budget), **round_.facts(settings)}) for line in round_.intro),
        "",
    ]
    # the round's changes on its own seeds; the baseline (runs of an earlier stage) on every seed it has
    settings = {key: runs.only(round_.seeds) if key[1] in variants else runs for key, runs in settings.items()}
    ranking: dict[str, dict[str, float]] = {}
    rival_ranking: dict[str, dict[str, float]] = {}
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
        for rival in round_.rivals:
            found = settings.get((*rival, env))
            own = None if found is None else found.only(round_.seeds)
            if own is not None and own.n >= MIN_SEEDS:
                rival_auc = per_seed(own, budget, "auc").mean()
                rival_ranking.setdefault(rival[1], {})[env] = relative_change(rival_auc, base_auc, ref_auc)
    complete = {v: float(np.mean(list(g.values()))) for v, g in ranking.items() if len(g) == len(ENVS)}
    lines += [f"### The {round_.ordinal} round's outcome", ""]
    if len(complete) < len(variants):
        waiting = sorted(variants - set(complete))
        return lines + [f"*(waiting for 3 seeds on every environment: {', '.join(waiting)})*", ""]
    lines += ["| variant | " + " | ".join(ENVS) + " | mean |", "|---|" + "---|" * (len(ENVS) + 1)]
    for variant, mean in sorted(complete.items(), key=lambda item: -item[1]):
        lines.append(f"| {variant} | " + " | ".join(f"{ranking[variant][e]:.2f}" for e in ENVS) + f" | {mean:.2f} |")
    if round_.train_time_bound is not None:
        ratios = round_.train_time_ratios or {}
        unmeasured = sorted(set(complete) - set(ratios))
        if unmeasured:
            return lines + ["", f"*(waiting for the `train()` benchmark of {', '.join(unmeasured)})*", ""]
        complete = {v: mean for v, mean in complete.items() if ratios[v] <= round_.train_time_bound}
        if not complete:
            bound = f"{round_.train_time_bound:g}"
            return lines + ["", f"By the rule, no change goes on: none stays within {bound} of PPOSGD's `train()`.", ""]
    best = max(complete, key=lambda v: complete[v])
    if complete[best] <= 0:
        return lines + ["", f"By the rule, no change goes on: none is ahead of the {round_.baseline_name} in the mean.", ""]
    if round_.rivals:
        rivals = {v: float(np.mean(list(g.values()))) for v, g in rival_ranking.items() if len(g) == len(ENVS)}
        if len(rivals) < len(round_.rivals):
            waiting = sorted({v for _, v in round_.rivals} - set(rivals))
            return lines + ["", f"*(waiting for 3 seeds on every environment of the rival(s): {', '.join(waiting)})*", ""]
        stated = "; ".join(f"`{v}` {mean:.3f}" for v, mean in sorted(rivals.items()))
        mine = f"**{best}** {complete[best]:.3f}"
        lines += ["", f"The means over the three environments, on the same seeds: {mine}; the rivals {stated}."]
        if complete[best] <= max(rivals.values()):
            return lines + ["", f"By the rule, no change goes on: **{best}** is not ahead of every rival in the mean.", ""]
        return lines + ["", f"By the rule, **{best}** goes on to the 1M-step, 5-seed stage.", ""]
    above = f"**{best}**'s mean over the three environments is {complete[best]:.3f}, above 0"
    return lines + ["", f"{above}: by the rule, **{best}** goes on to the 1M-step, 5-seed stage.", ""]


def stage_section(
    settings: dict[tuple[str, str, str], Runs], stage: Stage, variants: set[str], budget: int, figures: Path
) -> list[str]:
    """A round's choice at ``budget`` steps × 5 seeds: against PPOSGD (the second stage's verdicts, a family of its
    own), against the defaults the round built on, and the rule between the two."""
    chosen = sorted(variants)
    ordinal = stage.after.ordinal
    steps = ksteps(budget)
    incumbent = stage.incumbent
    intro = (
        f"The {ordinal} round's choice ({', '.join(f'`{v}`' for v in chosen)}), {steps} steps × {FINAL_SEEDS} seeds on"
        f" each environment (`benchmarks/sweeps/ablation.yml`, group `{stage.group}`), against"
        f" {incumbent.compared_with}. Against PPOSGD, the second stage's verdicts, with Holm's correction over this"
        " stage's own comparisons (candidate × 3 environments × 2 measures). **The rule** (fixed before this stage's"
        f" runs, as {stage.rule_as}): PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above"
        f" {incumbent.name}' on more of the three environments; otherwise {incumbent.name} stay."
    )
    lines = [f"## The {ordinal} round at {steps} steps × {FINAL_SEEDS} seeds", "", *textwrap.wrap(intro, 115), ""]
    candidates = {("ppokfac", v) for v in chosen}
    table, shown = final_rows(settings, candidates, budget, shown_baseline=incumbent.setting)
    if not shown:
        return lines + ["*(no runs of this stage yet)*", ""]
    lines += table
    for env, rows in shown.items():
        name = f"{stage.figures}_{env.split('-')[0].lower()}.png"
        plot(env, rows, budget, figures / name, baseline=incumbent.setting)
        lines += [f"![{env}, the {ordinal} round at {ksteps(budget)} steps](ablation/{name})", ""]
    lines += [
        f"### Against {incumbent.name}",
        "",
        *against_defaults_rows(settings, candidates, budget, (incumbent.setting, incumbent.label)),
        "### The rule's outcome",
        "",
    ]
    for variant in chosen:
        ahead = stage_outcome(settings, variant, budget, incumbent.setting)
        if ahead is None:
            lines += [f"*(`{variant}`: waiting for {FINAL_SEEDS} seeds on every environment)*", ""]
            continue
        chosen_default = variant if _wins(ahead) else incumbent.setting[1]
        lines += [
            f"`{variant}`'s mean AUC is above {incumbent.name}' on {len(ahead)} of {len(ENVS)} environments"
            f" ({', '.join(ahead) or 'none'}): by this stage's rule, PPOKFAC's default is **`{chosen_default}`**"
            f' (where the stages\' rules differ, the rule between stages decides: "{incumbent.heading[3:]}").',
            "",
        ]
    return lines


def stage_outcome(
    settings: dict[tuple[str, str, str], Runs], variant: str, budget: int, incumbent: tuple[str, str]
) -> list[str] | None:
    """The environments where a stage's candidate's mean AUC is above ``incumbent``'s (its rule counts them), or None
    while either has fewer than 5 seeds on some environment."""
    found = {env: (settings.get(("ppokfac", variant, env)), settings.get((*incumbent, env))) for env in ENVS}
    runs = {env: (mine, base) for env, (mine, base) in found.items() if mine is not None and base is not None}
    if len(runs) < len(ENVS) or any(r.n < FINAL_SEEDS for pair in runs.values() for r in pair):
        return None
    return ahead_on(runs, budget)  # type: ignore[arg-type]


def _wins(ahead: list[str]) -> bool:
    """A stage's rule: its candidate is ahead of the defaults it is set against on more than half of the environments."""
    return len(ahead) * 2 > len(ENVS)


def defaults_section(
    settings: dict[tuple[str, str, str], Runs], stages: Sequence[tuple[Stage, set[str]]], budget: int
) -> list[str]:
    """For each defaults that stages are set against, in the order of their first stage: every stage's outcome, and
    the rule between stages whose candidates both win theirs. Defaults none of whose stages has a candidate yet have
    no section."""
    incumbents = list(dict.fromkeys(stage.incumbent for stage, _ in stages))
    lines: list[str] = []
    for incumbent in incumbents:
        own = [(stage, chosen) for stage, chosen in stages if stage.incumbent == incumbent]
        if any(chosen for _, chosen in own):
            lines += _between_stages(settings, incumbent, own, budget)
    return lines


def _between_stages(
    settings: dict[tuple[str, str, str], Runs], incumbent: Incumbent, stages: Sequence[tuple[Stage, set[str]]], budget: int
) -> list[str]:
    """The stages set against ``incumbent``: each one's outcome, and the rule between them."""
    lines = [
        incumbent.heading,
        "",
        *incumbent.between_stages,
        "",
        f"| stage | candidate | ahead of {incumbent.name} on | ΔAUC / PPOSGD's, mean | its rule |",
        "|---|---|---|---|---|",
    ]
    winners: dict[str, float] = {}
    waiting = 0
    seen: set[str] = set()
    pposgd_ready = all((*PPOSGD, env) in settings and settings[(*PPOSGD, env)].n >= FINAL_SEEDS for env in ENVS)
    for stage, chosen in stages:
        for variant in sorted(chosen - seen):
            seen.add(variant)
            ahead = stage_outcome(settings, variant, budget, incumbent.setting)
            if ahead is None:
                lines.append(f"| {stage.group} | `{variant}` | *(waiting for {FINAL_SEEDS} seeds)* | | |")
                waiting += 1
                continue
            wins = _wins(ahead)
            where = f"{len(ahead)} of {len(ENVS)} ({', '.join(ahead) or 'none'})"
            if not pposgd_ready:
                lines.append(f"| {stage.group} | `{variant}` | {where} | *(PPOSGD: fewer than {FINAL_SEEDS} seeds)* | |")
                waiting += 1
                continue
            change = float(
                np.mean(
                    [
                        relative_change(
                            *(
                                per_seed(settings[(*key, env)], budget, "auc").mean()
                                for key in (("ppokfac", variant), incumbent.setting, PPOSGD)
                            )
                        )
                        for env in ENVS
                    ]
                )
            )
            if wins and math.isfinite(change) and variant not in dict(incumbent.unfit):
                winners[variant] = change
            outcome = ("wins" if wins else "loses") + (", cannot be a default" if variant in dict(incumbent.unfit) else "")
            lines.append(f"| {stage.group} | `{variant}` | {where} | {change:.2f} | {outcome} |")
    unfit = [f"`{variant}` cannot be a default: {why}." for variant, why in incumbent.unfit if variant in seen]
    lines += ["", *unfit] if unfit else []
    so_far = f" so far ({waiting} candidate(s) wait for runs)" if waiting else ""
    if winners:
        best = max(winners, key=lambda v: winners[v])  # the first of equals: the earlier stage's
        return lines + ["", f"By the rules, PPOKFAC's default is **`{best}`**{so_far}.", ""]
    return lines + ["", f"No decided candidate wins: PPOKFAC's default stays **`{incumbent.setting[1]}`**{so_far}.", ""]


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
    if final is not None and stages:
        lines += defaults_section(final, stages, FINAL_BUDGET)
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
