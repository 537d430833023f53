"""The ablation's tables and the rules that read them (docs/ablation.md): Welch's tests with Holm's correction over
each table's family, the second stage's verdicts against PPOSGD, and ACKTR's rules between two settings."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from ablation_rounds import (
    ACKTR_RULE_SEEDS,
    ACKTR_RULES,
    DEFAULTS,
    DEFAULTS_0_4,
    DEFAULTS_0_6,
    DEFAULTS_0_7,
    DEFAULTS_0_8,
    ENVS,
    FINAL_CHECKPOINTS,
    FINAL_SEEDS,
    MARGIN,
    MIN_SEEDS,
    PPOSGD,
    PUBLISHED_ACKTR,
    AcktrRule,
)
from curves import MEASURES, Runs, at, fmt, max_average, max_average_evaluation, per_seed
from judging import ALPHA, gap_closed, holm, mean_ci, not_inferior, verdict, welch


def label(runs: Runs) -> str:
    """The name of a setting on the page."""
    if (runs.algo, runs.variant) == DEFAULTS:
        return "PPOKFAC 0.2.0 defaults"
    if (runs.algo, runs.variant) == PPOSGD:
        return "PPOSGD"
    released = {DEFAULTS_0_4: "0.4.0", DEFAULTS_0_6: "0.6.0", DEFAULTS_0_7: "0.7.0", DEFAULTS_0_8: "0.8.0"}
    if (runs.algo, runs.variant) in released:
        return f"PPOKFAC {released[runs.algo, runs.variant]} defaults ({runs.variant})"
    return runs.variant if runs.algo == "ppokfac" else f"{runs.algo} {runs.variant}"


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


def ksteps(step: int) -> str:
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
    header = "| env | setting | seeds | AUC mean [95% CI] | " + " | ".join(f"R@{ksteps(c)}" for c in FINAL_CHECKPOINTS)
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
        f"| env | setting | ΔAUC vs {name} [95% CI], Holm p | ΔR@{ksteps(budget)} vs {name} [95% CI], Holm p |",
        "|---|---|---|---|",
    ]
    for (env, variant), row in cells.items():
        lines.append(f"| {env} | {variant} | " + " | ".join(row) + " |")
    return lines + [""] if cells else [f"*(the {name} and a candidate have {FINAL_SEEDS} seeds nowhere yet)*", ""]


def acktr_rows(settings: dict[tuple[str, str, str], Runs], candidates: set[tuple[str, str]], budget: int) -> list[str]:
    """ACKTR's defaults and candidates at ``budget`` steps beside the TD3 paper's ACKTR figures."""
    variants = ["default", *sorted(variant for algo, variant in candidates if algo == "acktr")]
    lines = [
        f"| env | setting | seeds | AUC mean | R@{ksteps(budget)} mean [95% CI] | max average return | max average evaluation "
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


def ahead_on(pairs: dict[str, tuple[Runs, Runs]], budget: int) -> list[str]:
    """The environments where the first setting's mean AUC is above the second's, the measure every rule between two
    settings counts.

    :param pairs: per environment, (the setting, the one it is set against)
    :param budget: the AUC's horizon
    """
    return [
        env
        for env, (mine, base) in pairs.items()
        if per_seed(mine, budget, "auc").mean() > per_seed(base, budget, "auc").mean()
    ]


def acktr_choice(settings: dict[tuple[str, str, str], Runs], budget: int, rule: AcktrRule) -> str | None:
    """The variant one of ACKTR's rules takes, read on the seeds it was written for; None while it waits for runs."""
    incumbent = _acktr_incumbent(settings, budget, rule)
    ahead = None if incumbent is None else _acktr_ahead(settings, budget, incumbent, rule.challenger)
    return None if incumbent is None or ahead is None else _acktr_taken(ahead, incumbent, rule.challenger)


def _acktr_incumbent(settings: dict[tuple[str, str, str], Runs], budget: int, rule: AcktrRule) -> str | None:
    """The variant a rule's challenger is set against: its own, or the earlier rule's choice (None while that waits)."""
    return rule.incumbent if isinstance(rule.incumbent, str) else acktr_choice(settings, budget, rule.incumbent)


def _acktr_taken(ahead: list[str], incumbent: str, challenger: str) -> str:
    """The challenger where it is ahead on more of the environments, else the incumbent."""
    return challenger if len(ahead) * 2 > len(PUBLISHED_ACKTR) else incumbent


def _acktr_ahead(settings: dict[tuple[str, str, str], Runs], budget: int, incumbent: str, challenger: str) -> list[str] | None:
    """The environments where the challenger's mean AUC is above the incumbent's; None until each has its seeds."""
    # later seeds of a setting (final_acktr_evaluated's) leave it as it was
    runs = {
        (v, env): None if found is None else found.only(ACKTR_RULE_SEEDS)
        for v in (incumbent, challenger)
        for env in PUBLISHED_ACKTR
        for found in [settings.get(("acktr", v, env))]
    }
    if any(r is None or r.n < MIN_SEEDS for r in runs.values()):
        return None
    return ahead_on({env: (runs[(challenger, env)], runs[(incumbent, env)]) for env in PUBLISHED_ACKTR}, budget)


def acktr_rule(settings: dict[tuple[str, str, str], Runs], budget: int, rule: AcktrRule) -> list[str]:
    """One of ACKTR's rules between two settings (``AcktrRule``), read on the seeds it was written for."""
    incumbent = _acktr_incumbent(settings, budget, rule)
    if incumbent is None:
        return [f"*(the rule between the choice above and `{rule.challenger}` waits for the rule above)*", ""]
    ahead = _acktr_ahead(settings, budget, incumbent, rule.challenger)
    if ahead is None:
        return [
            f"*(the rule between `{incumbent}` and `{rule.challenger}` waits for {MIN_SEEDS} seeds of each on every"
            " environment)*",
            "",
        ]
    chosen = _acktr_taken(ahead, incumbent, rule.challenger)
    after = f"setting by the rule above (`{incumbent}`) and {rule.between}"
    between = rule.between if isinstance(rule.incumbent, str) else after
    return [
        f"Between ACKTR's {between} the rule (written down before {rule.before}) takes the one",
        f"whose mean AUC is higher on more of the three environments: {rule.challenger_name} is ahead on",
        f"{len(ahead)} of 3 ({', '.join(ahead) or 'none'}), so the rule takes **`{chosen}`**.",
        "",
    ]
