"""Turn the sweep results (benchmarks/results/runs) into docs/results.md and its PNG plots.

For each of the report's claims: the numbers (final returns: mean of the last 100 training episodes at the
end of the run, over seeds), the plot (mean over seeds with a 95% bootstrap band), and a verdict computed by
one rule, stated in the page: two settings differ when Welch's 95% t confidence interval of the difference
of their mean final returns excludes 0, and tie otherwise. A claim is marked reproduced or not
reproduced only when every setting it involves has at least 3 finished seeds; otherwise it is "not measured
yet", with what is there. With 5 seeds or more the tables add the IQM and its 95% CI (rliable).

    python benchmarks/report.py            # reads benchmarks/results/runs, writes docs/results.md + docs/results/*.png
"""

from __future__ import annotations

import argparse
import ast
import csv
import itertools
import json
import math
import platform
import re
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402
from sweep import load_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "runs"
SWEEP = ROOT / "benchmarks" / "sweeps" / "report.yml"
DOCS = ROOT / "docs"
MIN_SEEDS = 3
BOOTSTRAP = 10_000
RNG_SEED = 0
EPOCHS = (1, 2, 4, 8)  # question 3: 1 is ACKTR, 2 PPOKFAC's default
DELTA = 0.002  # the report's trust-region radius δ for the KL-adaptive rule
LABELS = {
    ("ppokfac", "default"): "PPOKFAC",
    ("pposgd", "default"): "PPOSGD",
    ("acktr", "default"): "ACKTR (PPOKFAC, 1 epoch)",
    ("ppokfac", "n_epochs_4"): "PPOKFAC, 4 epochs",
    ("ppokfac", "n_epochs_8"): "PPOKFAC, 8 epochs",
    ("ppokfac", "n_steps_1024"): "PPOKFAC, batch 1024",
    ("ppokfac", "n_steps_4096"): "PPOKFAC, batch 4096",
    ("ppokfac", "linear_lr"): "PPOKFAC, η decayed linearly",
    ("ppokfac", "delta_0.01"): "PPOKFAC, δ 0.01",
}
# the report's sample-complexity claim: PPOKFAC against PPOSGD
SAMPLE_COMPLEXITY_CLAIM = {
    "HalfCheetah-v5": "better",
    "Hopper-v5": "better",
    "Reacher-v5": "better",
    "InvertedDoublePendulum-v5": "tie",
    "Swimmer-v5": "worse",
}
# published mean returns at about 1M steps (shared/reference/kfac-facts.md), older env versions
PUBLISHED = {
    "openai/baselines ppo2 (v1, 6 seeds)": {
        "HalfCheetah": 1669,
        "Hopper": 2316,
        "Reacher": -6.71,
        "Swimmer": 111,
        "InvertedDoublePendulum": 7103,
    },
    "TD3 paper, ACKTR (max avg, v1)": {"HalfCheetah": 1450, "Hopper": 2428, "Reacher": -4.26, "InvertedDoublePendulum": 9082},
    "TD3 paper, PPO (max avg, v1)": {"HalfCheetah": 1795, "Hopper": 2165, "Reacher": -6.18, "InvertedDoublePendulum": 8978},
    "rl-zoo3 PPO, tuned (v3, 1 agent)": {"HalfCheetah": 5819, "Hopper": 2410, "Swimmer": 282},
    "rl-zoo3 A2C (v3, 1 agent)": {"HalfCheetah": 3041, "Hopper": 733, "Swimmer": 201},
}


@dataclass
class Curve:
    timesteps: np.ndarray
    iterations: np.ndarray
    mean_return: np.ndarray
    train_time: np.ndarray
    wall_time: np.ndarray
    # per iteration, NaN where a run did not record it (PPOSGD's KL before the harness measured it; trust
    # scale outside K-FAC)
    learning_rate: np.ndarray | None = None
    kl: np.ndarray | None = None
    trust_scale: np.ndarray | None = None


@dataclass
class Setting:
    """All finished seeds of one algorithm, variant, env and length."""

    algo: str
    variant: str
    env: str
    n_timesteps: int
    finals: list[float]
    curves: list[Curve]
    summaries: list[dict]

    @property
    def label(self) -> str:
        return LABELS.get((self.algo, self.variant), f"{self.algo} {self.variant}")

    @property
    def n(self) -> int:
        return len(self.finals)


def load(results: Path, only: set[tuple[str, str]] | None = None) -> dict[tuple[str, str, str], Setting]:
    """The finished 1-process runs in ``results``, by (algorithm, variant, environment).

    :param results: the folder of the runs
    :param only: the (algorithm, variant) pairs to read (the report's sweep's), None for every run: other sweeps'
        runs (the ablation's) share the folder
    """
    settings: dict[tuple[str, str, str], Setting] = {}
    for summary_path in sorted(results.glob("*.json")):
        summary = json.loads(summary_path.read_text())
        if summary.get("world_size", 1) != 1:  # data-parallel runs answer another question (docs/distributed.md)
            continue
        if only is not None and (summary["algo"], summary["variant"]) not in only:
            continue
        with open(summary_path.with_suffix(".csv")) as file:
            rows = [r for r in csv.DictReader(file) if r["mean_return"]]
        curve = Curve(*(np.array([float(r.get(k) or "nan") for r in rows]) for k in Curve.__dataclass_fields__))
        key = (summary["algo"], summary["variant"], summary["env"])
        setting = settings.setdefault(key, Setting(*key, summary["n_timesteps"], [], [], []))
        setting.finals.append(summary["final_return"])
        setting.curves.append(curve)
        setting.summaries.append(summary)
    return settings


# ------------------------------------------------------------------------------------------------------ statistics


def mean_ci(values: list[float] | np.ndarray) -> tuple[float, float]:
    """The 95% Student t interval of the mean over seeds."""
    values = np.asarray(values, dtype=float)
    if values.std() == 0:
        return float(values[0]), float(values[0])
    low, high = stats.ttest_1samp(values, 0.0).confidence_interval(0.95)
    return float(low), float(high)


def difference_ci(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of a − mean of b, and Welch's 95% t interval of that difference (unequal variances).

    Not a bootstrap: with 3 seeds a percentile bootstrap cannot reach past the seeds' own range and covers far
    less than 95%, so one seed standing apart could make two settings "differ".
    """
    a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    difference = float(a_.mean() - b_.mean())
    if a_.std() == 0 and b_.std() == 0:  # no spread at all: Welch's degrees of freedom are undefined
        return difference, difference, difference
    low, high = stats.ttest_ind(a_, b_, equal_var=False).confidence_interval(0.95)
    return difference, float(low), float(high)


def compare(a: Setting | None, b: Setting | None) -> str:
    """'better', 'worse', 'tie' (a against b), or 'unmeasured' below MIN_SEEDS."""
    if a is None or b is None or a.n < MIN_SEEDS or b.n < MIN_SEEDS:
        return "unmeasured"
    _, low, high = difference_ci(a.finals, b.finals)
    return "better" if low > 0 else "worse" if high < 0 else "tie"


def iqm_ci(values: list[float]) -> str:
    if len(values) < 5:
        return ""
    from rliable import library, metrics

    score, ci = library.get_interval_estimates(
        {"x": np.asarray(values, dtype=float)[:, None]},
        lambda x: np.array([metrics.aggregate_iqm(x)]),
        reps=BOOTSTRAP,
        random_state=np.random.RandomState(RNG_SEED),
    )
    return f"{score['x'][0]:.1f} [{ci['x'][0][0]:.1f}, {ci['x'][1][0]:.1f}]"


# ----------------------------------------------------------------------------------------------------------- plots


def band(setting: Setting, x_of: str, grid: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Mean over seeds on the grid and its 95% bootstrap band (the grid is cut to where every seed has data)."""
    ys = []
    end = min(getattr(c, x_of)[-1] for c in setting.curves)
    grid = grid[grid <= end]
    for c in setting.curves:
        ys.append(np.interp(grid, getattr(c, x_of), c.mean_return))
    ys_ = np.array(ys)
    boots = ys_[rng.integers(0, len(ys_), (2000, len(ys_)))].mean(axis=1)
    return grid, ys_.mean(0), np.percentile(boots, 2.5, axis=0), np.percentile(boots, 97.5, axis=0)


def plot(panels: list[tuple[str, list[Setting]]], x_of: str, path: Path, rng: np.random.Generator) -> None:
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    for ax, (title, settings) in zip(axes[0], panels):
        for setting in settings:
            last = max(getattr(c, x_of)[-1] for c in setting.curves)
            grid = np.linspace(0, last, 200)
            x, mean, low, high = band(setting, x_of, grid, rng)
            (line,) = ax.plot(x, mean, label=f"{setting.label} ({setting.n} seeds)")
            ax.fill_between(x, low, high, alpha=0.2, color=line.get_color())
        ax.set_title(title)
        ax.set_xlabel({"timesteps": "timesteps", "iterations": "updates (batches)"}[x_of])
        ax.set_ylabel("mean return, last 100 episodes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------------------- report


class Report:
    def __init__(self, settings: dict[tuple[str, str, str], Setting], figures: Path) -> None:
        self.settings = settings
        self.figures = figures
        self.rng = np.random.default_rng(RNG_SEED)
        self.lines: list[str] = []
        self.current = ""
        self.first_section: int | None = None  # where the summary goes
        self.verdicts: list[tuple[str, str, str]] = []  # (section, outcome, evidence)

    def get(self, algo: str, env: str, variant: str = "default") -> Setting | None:
        return self.settings.get((algo, variant, env))

    def out(self, *lines: str) -> None:
        self.lines.extend(lines)

    def figure(self, name: str, panels: list[tuple[str, list[Setting]]], x_of: str = "timesteps") -> None:
        panels = [(t, [s for s in ss if s is not None]) for t, ss in panels]
        panels = [(t, ss) for t, ss in panels if ss]
        if not panels:
            self.out("*(no finished runs yet)*", "")
            return
        plot(panels, x_of, self.figures / f"{name}.png", self.rng)
        self.out(f"![{name}](results/{name}.png)", "")

    def table(self, rows: list[Setting | None]) -> None:
        present = [s for s in rows if s is not None]
        if not present:
            return
        with_iqm = any(s.n >= 5 for s in present)
        self.out(
            "| env | setting | seeds | final return: mean [95% CI] | per seed |" + (" IQM [95% CI] |" if with_iqm else ""),
            "|---|---|---|---|---|" + ("---|" if with_iqm else ""),
        )
        for s in present:
            ci = " [{:.1f}, {:.1f}]".format(*mean_ci(s.finals)) if s.n > 1 else ""
            seeds = " / ".join(f"{v:.0f}" if abs(v) >= 100 else f"{v:.2f}" for v in s.finals)
            row = f"| {s.env} | {s.label} | {s.n} | {np.mean(s.finals):.1f}{ci} | {seeds} |"
            self.out(row + (f" {iqm_ci(s.finals)} |" if with_iqm else ""))
        self.out("")

    def section(self, title: str) -> None:
        if self.first_section is None:
            self.first_section = len(self.lines)
        self.current = title
        self.out(f"## {title}", "")

    def verdict(self, outcome: str, evidence: str) -> None:
        self.verdicts.append((self.current, outcome, evidence))
        self.out(f"**Verdict: {outcome}.** {evidence}", "")

    def summary(self) -> list[str]:
        lines = ["## Summary", "", "| question | verdict | evidence |", "|---|---|---|"]
        for title, outcome, evidence in self.verdicts:
            anchor = re.sub(r"[^a-z0-9 -]", "", title.lower()).strip().replace(" ", "-")
            lines.append(f"| [{title}](#{anchor}) | **{outcome}** | {evidence} |")
        return lines + [""]

    def reproduce(self, *groups: str) -> None:
        self.out(
            f"Reproduce: `python benchmarks/sweep.py benchmarks/sweeps/report.yml --groups {' '.join(groups)}`, then "
            "`python benchmarks/report.py`.",
            "",
        )


def comparison_words(result: str, a: str, b: str) -> str:
    return {"better": f"{a} > {b}", "worse": f"{a} < {b}", "tie": f"{a} ≈ {b} (tie)", "unmeasured": "not measured"}[result]


def write_report(settings: dict[tuple[str, str, str], Setting], out: Path) -> None:
    r = Report(settings, out.parent / "results")
    envs = ["HalfCheetah-v5", "Hopper-v5", "Reacher-v5", "InvertedDoublePendulum-v5", "Swimmer-v5"]
    machines = sorted({s["machine"].split(" ", 1)[1] for st in settings.values() for s in st.summaries})
    versions = sorted({json.dumps(s["versions"], sort_keys=True) for st in settings.values() for s in st.summaries})
    n_runs = sum(st.n for st in settings.values())
    r.out(
        "# Results: the report's questions, measured here",
        "",
        "<!-- generated by `python benchmarks/report.py` from benchmarks/results/runs; do not edit by hand -->",
        "",
        "Song & Wu's report asks four questions of PPOKFAC (its Experiments section). Here each is answered on",
        "gymnasium MuJoCo `-v5` with this repository's code, from the runs in `benchmarks/results/runs` "
        f"({n_runs} finished run{'s' if n_runs != 1 else ''} so far).",
        "",
        "- **The runs.** `python benchmarks/sweep.py benchmarks/sweeps/report.yml` (resumable; see",
        "  `benchmarks/README.md`). Every run uses the packaged rl-zoo3 hyperparameters (`sb3_kfac/zoo/hyperparams`,",
        "  {doc}`zoo`) with PPOKFAC's and ACKTR's set to the report's (`report_settings()`, the sweep file's `base`)",
        "  through rl-zoo3's experiment manager, one torch thread per run, 2 runs at a time.",
        f"- **Machine:** {', '.join(machines) or 'n/a'}; versions {', '.join(versions) or 'n/a'}.",
        "- **Return** is the report's measure: the mean return of the last 100 training episodes (raw rewards, from",
        "  the Monitor under VecNormalize). The final return is that at the end of the run (1M steps).",
        "- **Curves:** the mean over seeds, with a 95% bootstrap band over seeds (each seed's curve interpolated on",
        "  a common grid). At 3 seeds the band is narrower than the t intervals below: a picture, not the test.",
        "- **Final returns** in the tables: the mean over seeds with its 95% Student t interval.",
        "- **Verdict rule:** two settings differ when Welch's 95% t interval of the difference of their mean final",
        "  returns (unequal variances) excludes 0; otherwise they tie. Not a bootstrap: with 3 seeds a percentile",
        "  bootstrap cannot reach past the seeds' own range and covers far less than 95%, so one seed standing",
        "  apart could make two settings differ. At 3 seeds only clear differences separate, and a tie is no",
        f"  evidence of equality. A claim is marked reproduced or not only when every setting in it has at least {MIN_SEEDS}",
        "  finished seeds; with 5 or more, the tables add the IQM and its 95% CI (rliable's bootstrap).",
        "- **Regenerate this page:** `python benchmarks/report.py`.",
        "",
    )

    # 1. sample complexity
    r.section("1. Sample complexity: PPOKFAC against PPOSGD (and ACKTR)")
    r.out(
        "The report: PPOKFAC beats PPOSGD on HalfCheetah, Reacher and Hopper, ties on InvertedDoublePendulum;",
        "PPOSGD beats PPOKFAC on Swimmer.",
        "",
    )
    r.reproduce("sample_complexity", "sample_complexity_seeds_3_4")
    r.figure("sample_complexity", [(e, [r.get(a, e) for a in ("ppokfac", "pposgd", "acktr")]) for e in envs])
    r.table([r.get(a, e) for e in envs for a in ("ppokfac", "pposgd", "acktr")])
    expected = SAMPLE_COMPLEXITY_CLAIM
    outcomes = {e: compare(r.get("ppokfac", e), r.get("pposgd", e)) for e in envs}
    r.out("| env | the report | measured here (final return) | agrees |", "|---|---|---|---|")
    for e in envs:
        agrees = "—" if outcomes[e] == "unmeasured" else "yes" if outcomes[e] == expected[e] else "no"
        r.out(
            f"| {e} | {comparison_words(expected[e], 'PPOKFAC', 'PPOSGD')} | "
            f"{comparison_words(outcomes[e], 'PPOKFAC', 'PPOSGD')} | {agrees} |"
        )
    r.out("")
    measured = [e for e in envs if outcomes[e] != "unmeasured"]
    if len(measured) < len(envs):
        r.verdict(
            "not measured yet" if not measured else "partly measured",
            f"Environments with {MIN_SEEDS} seeds of both algorithms so far: {len(measured)} of {len(envs)}"
            + (f" ({', '.join(measured)})." if measured else "."),
        )
    else:
        agree = [e for e in envs if outcomes[e] == expected[e]]
        outcome = "reproduced" if len(agree) == len(envs) else "not reproduced" if not agree else "partly reproduced"
        ties = [e for e in envs if e not in agree and outcomes[e] == "tie"]
        differ = [f"{e} ({comparison_words(outcomes[e], 'PPOKFAC', 'PPOSGD')})" for e in envs if e not in agree + ties]
        others = ([f"a tie where the report has a winner on {', '.join(ties)} (no evidence either way)"] if ties else []) + (
            [f"another difference than the report's on {', '.join(differ)}"] if differ else []
        )
        r.verdict(
            outcome,
            f"The comparison agrees with the report on {len(agree)} of {len(envs)} environments"
            + (f"; {'; '.join(others)}." if others else "."),
        )

    r.out("### Beside the published numbers", "")
    r.out(
        "Mean returns at about 1M steps from other codes (`shared/reference/kfac-facts.md`). They used older env",
        "versions (v1/v3; v5 differs in its models and reward details), other seeds and other measures (some report",
        "the maximum average return): a rough scale, not a test.",
        "",
    )
    header = ["HalfCheetah", "Hopper", "Reacher", "Swimmer", "InvertedDoublePendulum"]
    r.out("| source | " + " | ".join(header) + " |", "|---|" + "---|" * len(header))
    for algo in ("ppokfac", "pposgd", "acktr"):
        cells = []
        for env in header:
            s = r.get(algo, f"{env}-v5")
            cells.append(f"{np.mean(s.finals):.1f} ({s.n})" if s else "—")
        r.out(f"| **ours: {LABELS[(algo, 'default')]}** (v5, seeds) | " + " | ".join(cells) + " |")
    for source, numbers in PUBLISHED.items():
        r.out(f"| {source} | " + " | ".join(str(numbers.get(e, "—")) for e in header) + " |")
    r.out("")

    # 2. batch size
    r.section("2. Batch size")
    r.out(
        "The report: larger batches are more efficient per update, smaller ones per timestep. PPOKFAC with 1024, 2048",
        "and 4096 samples per update on Hopper and HalfCheetah, against timesteps and against updates.",
        "",
    )
    batch_envs = ["Hopper-v5", "HalfCheetah-v5"]
    variants = ["n_steps_1024", "default", "n_steps_4096"]
    r.reproduce("sample_complexity", "batch_size")
    r.figure("batch_size_timesteps", [(e, [r.get("ppokfac", e, v) for v in variants]) for e in batch_envs])
    r.figure("batch_size_updates", [(e, [r.get("ppokfac", e, v) for v in variants]) for e in batch_envs], "iterations")
    r.table([r.get("ppokfac", e, v) for e in batch_envs for v in variants])
    per_update, per_timestep = [], []
    leads = 0  # environments where the larger batch's mean is ahead per update, whether or not it separates
    for e in batch_envs:
        small, large = r.get("ppokfac", e, "n_steps_1024"), r.get("ppokfac", e, "n_steps_4096")
        if small is None or large is None or min(small.n, large.n) < MIN_SEEDS:
            per_update.append((e, "unmeasured", ""))
            per_timestep.append((e, "unmeasured", ""))
            continue
        # at the number of updates the 4096 runs end with (1M / 4096), the 1024 runs' return
        k = min(c.iterations[-1] for c in large.curves)
        at_k = [float(np.interp(k, c.iterations, c.mean_return)) for c in small.curves]
        result = compare(large, _at(small, at_k))
        leads += bool(np.mean(large.finals) > np.mean(at_k))
        per_update.append(
            (e, result, f"after {k:.0f} updates: batch 4096 {np.mean(large.finals):.1f}, batch 1024 {np.mean(at_k):.1f}")
        )
        per_timestep.append(
            (
                e,
                compare(small, large),
                f"at the end: batch 1024 {np.mean(small.finals):.1f}, batch 4096 {np.mean(large.finals):.1f}",
            )
        )
    r.out("| env | the same number of updates | numbers | the same number of timesteps | numbers |", "|---|---|---|---|---|")
    for (e, result, text), (_, by_steps, steps_text) in zip(per_update, per_timestep):
        r.out(
            f"| {e} | {comparison_words(result, '4096', '1024')} | {text} | "
            f"{comparison_words(by_steps, '1024', '4096')} | {steps_text} |"
        )
    r.out("")
    r.out(
        "The verdict is on the issue's claim, per update. The report also finds smaller batches ahead per timestep",
        "(the right-hand columns), which follows from their taking more updates for the same samples.",
        "",
    )
    if all(res != "unmeasured" for _, res, _ in per_update):
        r.out(
            f"In the mean over seeds, the larger batch is ahead at the same number of updates on {leads} of"
            f" {len(batch_envs)} environments (the plot against updates); the verdict asks whether that separates.",
            "",
        )
    _claim_verdict(r, [res for _, res, _ in per_update], "better", "Per update, the larger batch is ahead")

    # 3. epochs
    r.section("3. Epochs")
    r.out(
        "The report: more epochs do not help, and one epoch (ACKTR) is usually best. PPOKFAC with 1 (ACKTR), 2, 4 and",
        "8 epochs on Hopper and HalfCheetah.",
        "",
    )

    def epoch_settings(e: str) -> list[Setting | None]:  # in the order of EPOCHS
        return [r.get("acktr", e), r.get("ppokfac", e), r.get("ppokfac", e, "n_epochs_4"), r.get("ppokfac", e, "n_epochs_8")]

    r.reproduce("sample_complexity", "epochs")
    r.figure("epochs", [(e, epoch_settings(e)) for e in batch_envs])
    r.table([s for e in batch_envs for s in epoch_settings(e)])
    # every pair, more epochs against fewer: "one epoch is best" must hold against 4 and 8 as well as 2
    pairs = [(more, fewer) for fewer, more in itertools.combinations(EPOCHS, 2)]
    rows = []
    for e in batch_envs:
        by_epochs = dict(zip(EPOCHS, epoch_settings(e)))
        rows.append((e, {(m, f): compare(by_epochs[m], by_epochs[f]) for m, f in pairs}))
    r.out("| env | " + " | ".join(f"{m} vs {f}" for m, f in pairs) + " |", "|---|" + "---|" * len(pairs))
    for e, results in rows:
        r.out(f"| {e} | " + " | ".join(comparison_words(results[m, f], str(m), str(f)) for m, f in pairs) + " |")
    r.out("", "Epochs: 1 is ACKTR, 2 PPOKFAC's default.", "")
    if any(x == "unmeasured" for _, results in rows for x in results.values()):
        r.verdict("not measured yet", f"Some epoch settings have fewer than {MIN_SEEDS} finished seeds.")
    else:
        helped = sum(x == "better" for _, results in rows for x in results.values())
        acktr = sum(all(results[m, 1] in ("worse", "tie") for m in EPOCHS[1:]) for _, results in rows)
        # every "m vs 1" is among the pairs, so no help at all already means one epoch is never beaten
        outcome = "reproduced" if helped == 0 else "partly reproduced" if acktr else "not reproduced"
        r.verdict(
            outcome,
            f"More epochs beat fewer in {helped} of {len(rows) * len(pairs)} comparisons; no other number of epochs "
            f"beats one epoch (ACKTR) on {acktr} of {len(rows)} environments.",
        )

    # 4. optimization time
    r.section("4. Optimization time")
    r.out(
        "The report: K-FAC spends less time optimizing (2 K-FAC steps against 320 Adam steps per batch of 2048). Time",
        "in `train()` per iteration and in total, PPOKFAC against PPOSGD, one torch thread, from the same runs as",
        "question 1 (two runs shared the machine's two cores). `benchmarks/bench_train_time.py` measures the same",
        "side by side in one process ({doc}`benchmarks`).",
        "",
    )
    r.reproduce("sample_complexity")
    r.out(
        "| env | PPOKFAC ms / iteration | PPOSGD ms / iteration | ratio | PPOKFAC total train() s | PPOSGD total s | "
        "PPOKFAC total wall s | PPOSGD total wall s |",
        "|---|---|---|---|---|---|---|---|",
    )
    ratios = []
    for e in envs:
        k, s = r.get("ppokfac", e), r.get("pposgd", e)
        if k is None or s is None:
            continue
        per_k = np.mean([x["train_time"] / x["iterations"] for x in k.summaries]) * 1000
        per_s = np.mean([x["train_time"] / x["iterations"] for x in s.summaries]) * 1000
        ratios.append((per_k / per_s, min(k.n, s.n), e))
        r.out(
            f"| {e} | {per_k:.1f} | {per_s:.1f} | {per_k / per_s:.3f} | "
            f"{np.mean([x['train_time'] for x in k.summaries]):.0f} | {np.mean([x['train_time'] for x in s.summaries]):.0f} | "
            f"{np.mean([x['wall_time'] for x in k.summaries]):.0f} | {np.mean([x['wall_time'] for x in s.summaries]):.0f} |"
        )
    r.out("")
    cheetah = [r.get("ppokfac", "HalfCheetah-v5"), r.get("pposgd", "HalfCheetah-v5")]
    if all(cheetah):
        _time_figure(r, cheetah)
    ratios = [(x, e) for x, n, e in ratios if n >= MIN_SEEDS]
    if not ratios:
        r.verdict("not measured yet", f"No environment has {MIN_SEEDS} seeds of both algorithms yet.")
    else:
        outcome = "reproduced" if all(x < 1 for x, _ in ratios) else "not reproduced"
        low, high = min(x for x, _ in ratios), max(x for x, _ in ratios)
        span = f"{low:.3f}" if f"{low:.3f}" == f"{high:.3f}" else f"{low:.3f}–{high:.3f}"
        where = ", ".join(e for _, e in ratios)
        r.verdict(
            outcome, f"PPOKFAC's time in train() is {span} of PPOSGD's on {len(ratios)} of {len(envs)} environments ({where})."
        )

    # 5. Swimmer
    r.section("5. Swimmer with a linearly decayed learning rate")
    r.out(
        "The report: PPOSGD beats PPOKFAC on Swimmer with either learning-rate rule (KL-adapted, or decayed linearly",
        "from 0.03 to 0).",
        "",
    )
    swimmer = [r.get("ppokfac", "Swimmer-v5"), r.get("ppokfac", "Swimmer-v5", "linear_lr"), r.get("pposgd", "Swimmer-v5")]
    r.reproduce("sample_complexity", "swimmer_linear_lr")
    r.figure("swimmer", [("Swimmer-v5", swimmer)])
    r.table(swimmer)
    results = [compare(swimmer[2], swimmer[0]), compare(swimmer[2], swimmer[1])]
    r.out(
        f"PPOSGD against PPOKFAC (adapted): {comparison_words(results[0], 'PPOSGD', 'PPOKFAC')}; against PPOKFAC "
        f"(linear): {comparison_words(results[1], 'PPOSGD', 'PPOKFAC')}.",
        "",
    )
    _claim_verdict(r, results, "better", "PPOSGD is ahead")

    _humanoid(r)
    write_final_returns(r, envs, r.figures / "final_returns.md")

    steps = {key: row for key, setting in r.settings.items() if (row := step_size_row(setting)) is not None}
    kl_ratio = _step_size_section(r, envs, steps)
    _wider_trust_region(r, steps)
    _discussion(r, outcomes, kl_ratio, steps)
    at = r.first_section or 0
    r.lines[at:at] = r.summary()
    out.write_text("\n".join(r.lines).rstrip() + "\n")


def write_final_returns(r: Report, envs: list[str], path: Path) -> None:
    """The final returns of question 1 as one table, for the algorithm pages to include (``{include}``)."""
    algos = ("ppokfac", "pposgd", "acktr")
    lines = [
        "| env (`-v5`, 1M steps) | " + " | ".join(LABELS[a, "default"] for a in algos) + " |",
        "|---|" + "---|" * len(algos),
    ]
    for e in envs:
        cells = []
        for a in algos:
            s = r.get(a, e)
            cells.append("—" if s is None else f"{np.mean(s.finals):.1f} ({s.n} seed{'s' if s.n > 1 else ''})")
        lines.append(f"| {e} | " + " | ".join(cells) + " |")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        "<!-- generated by `python benchmarks/report.py`; do not edit by hand -->\n\n"
        "Final return: the mean over seeds of the mean return of the last 100 training episodes at 1M steps, the\n"
        "packaged rl-zoo3 settings with PPOKFAC's and ACKTR's set to the report's (`report_settings()`). Intervals,\n"
        "curves and the verdicts on the report's claims:\n"
        "{doc}`results`.\n\n" + "\n".join(lines) + "\n"
    )


def _humanoid(r: Report) -> None:
    """What was run on Humanoid, and what the report's 10M steps with 3 seeds would cost at the same pace."""
    r.section("Humanoid")
    humanoid = [r.get("ppokfac", "Humanoid-v5"), r.get("pposgd", "Humanoid-v5")]
    present = [s for s in humanoid if s is not None]
    ran = (
        "; ".join(f"{s.label} {s.n_timesteps / 1e6:g}M steps, {s.n} seed{'s' if s.n > 1 else ''}" for s in present)
        if present
        else "nothing yet"
    )
    r.out(
        "The report trains Humanoid (256, 256) for 10M steps: PPOKFAC starts behind and passes PPOSGD only at about",
        f"4M. What was run here, the sweep's `humanoid` group: {ran}.",
        "",
    )
    r.reproduce("humanoid")
    r.figure("humanoid", [("Humanoid-v5", humanoid)])
    r.table(humanoid)
    # the wall time of these runs (one core each, the machine's other core busy with the other run) at 10M steps
    hours = {s.label: np.mean([x["wall_time"] / x["timesteps"] for x in s.summaries]) * 1e7 / 3600 for s in present}
    if len(hours) == 2:
        total = 3 * sum(hours.values())
        r.out(
            "At the pace of these runs, 10M steps take "
            + " and ".join(f"{h:.1f} h ({label})" for label, h in hours.items())
            + f" per seed: the report's length with 3 seeds of each is about {total:.0f} h of runs, {total / 2:.0f} h",
            f"with two at a time as here. Final returns at {present[0].n_timesteps / 1e6:g}M: "
            + ", ".join(f"{s.label} {np.mean(s.finals):.0f}" for s in present)
            + (" (in the report PPOKFAC is still behind at this point)." if present[0].n_timesteps < 4_000_000 else "."),
            "",
        )
        leader, since = lead_since(present[0], present[1])
        r.out(
            f"On these curves {leader.label} leads "
            + ("all along" if since is None else f"from {since / 1e6:.2f}M steps to the end")
            + (f" ({present[0].n} seed{'s' if present[0].n > 1 else ''}: no verdict)." if present[0].n < MIN_SEEDS else "."),
            "",
        )
        for setting in present:
            lr0 = linear_schedule_start(setting)
            if lr0 is not None and setting.n_timesteps < 10_000_000:
                # SB3's linear schedule reaches 0 at the end of learn(), so a shorter run decays faster
                r.out(
                    f"{setting.label}'s learning rate decays linearly from {lr0:.2g} to 0 over each run, here over",
                    f"{setting.n_timesteps / 1e6:g}M steps: its mean over the run is {lr0 / 2:.2g}, against "
                    f"{lr0 * (1 - setting.n_timesteps / 2e7):.2g} over the same steps of the report's 10M schedule.",
                    "",
                )
        seeds = min(s.n for s in present)
        lead = "all along" if since is None else f"from {since / 1e6:.2f}M steps on"
        finals = ", ".join(f"{s.label} {np.mean(s.finals):.0f}" for s in present)
        evidence = (
            f"{present[0].n_timesteps / 1e6:g}M steps, {seeds} seed{'s' if seeds > 1 else ''} each: {leader.label} leads "
            f"{lead} ({finals} at the end), where the report has PPOKFAC "
            f"behind until about 4M; fewer than {MIN_SEEDS} seeds give no verdict. 10M steps with 3 seeds: about "
            f"{total / 2:.0f} h of this machine."
        )
    else:
        evidence = f"10M steps with several seeds do not fit; fewer than {MIN_SEEDS} seeds give no verdict."
    r.verdict("not measurable here", evidence)


def _step_size_figure(r: Report, envs: list[str]) -> None:
    """η and the per-update KL against timesteps (median over seeds, smoothed over 10 updates), δ marked."""
    if not envs:
        return
    fig, axes = plt.subplots(2, len(envs), figsize=(4.6 * len(envs), 5.6), squeeze=False, sharex=True)
    for column, env in enumerate(envs):
        for i, algo in enumerate(("ppokfac", "acktr", "pposgd")):
            setting = r.get(algo, env)
            if setting is None:
                continue
            for row, of in enumerate(("learning_rate", "kl")):
                curves = [c for c in setting.curves if getattr(c, of) is not None and np.isfinite(getattr(c, of)).any()]
                if not curves:
                    continue
                n = min(len(c.timesteps) for c in curves)
                values = np.nanmedian(np.array([getattr(c, of)[:n] for c in curves]), axis=0)
                smooth = np.convolve(values, np.ones(10) / 10, mode="valid")
                axes[row][column].plot(
                    curves[0].timesteps[9:n], smooth, color=f"C{i}", label=f"{setting.label} ({len(curves)})"
                )
        axes[0][column].set_title(env)
        axes[0][column].set_ylabel("η")
        axes[1][column].set_ylabel("KL(π_old ‖ π_new) per update")
        axes[1][column].set_xlabel("timesteps")
        for row in (0, 1):
            axes[row][column].set_yscale("log")
            axes[row][column].grid(alpha=0.3)
        for level, style in ((DELTA / 2, ":"), (DELTA, "--"), (2 * DELTA, ":")):
            axes[1][column].axhline(level, color="k", linestyle=style, linewidth=0.8)
        axes[0][column].legend(fontsize=7)
    fig.tight_layout()
    r.figures.mkdir(parents=True, exist_ok=True)
    fig.savefig(r.figures / "step_size.png", dpi=110)
    plt.close(fig)
    r.out(
        "![step_size](results/step_size.png)",
        "",
        "Median over seeds, smoothed over 10 updates; dashed: δ, dotted: δ/2 and 2δ, where the rule changes η.",
        "",
    )


def _wider_trust_region(r: Report, steps: dict[tuple[str, str, str], dict[str, float]]) -> None:
    """Not one of the report's claims: PPOKFAC with δ 0.01 on Hopper, against δ 0.002 and PPOSGD."""
    env = "Hopper-v5"
    wide, default, sgd = r.get("ppokfac", env, "delta_0.01"), r.get("ppokfac", env), r.get("pposgd", env)
    r.out("## Beyond the report: a wider trust region on Hopper", "")
    r.out(
        f"Not one of the report's experiments. PPOKFAC with δ = 0.01 (5 times the report's {DELTA}), everything",
        "else as in question 1, to see whether the step size per update accounts for the gap to PPOSGD.",
        "",
    )
    r.reproduce("sample_complexity", "trust_region_radius")
    r.figure("trust_region_radius", [(env, [default, wide, sgd])])
    r.table([default, wide, sgd])
    r.out(
        f"δ 0.01 against δ {DELTA}: {comparison_words(compare(wide, default), '0.01', str(DELTA))}; "
        f"against PPOSGD: {comparison_words(compare(wide, sgd), 'PPOKFAC δ 0.01', 'PPOSGD')}.",
        "",
    )
    a, b = steps.get(("ppokfac", "default", env)), steps.get(("ppokfac", "delta_0.01", env))
    if a is not None and b is not None and wide is not None and default is not None and sgd is not None:
        r.out(
            f"The wider radius moves the policy {b['kl'] / a['kl']:.1f} times as far per update (KL {a['kl']:.2g} →"
            f" {b['kl']:.2g}, second-half medians, the table above) and the mean final return from"
            f" {np.mean(default.finals):.0f} to {np.mean(wide.finals):.0f}, against PPOSGD's {np.mean(sgd.finals):.0f}.",
            "",
        )


def _discussion(
    r: Report, outcomes: dict[str, str], kl_ratio: float | None, steps: dict[tuple[str, str, str], dict[str, float]]
) -> None:
    r.out("## What may explain the differences", "")
    disagree = [e for e, o in outcomes.items() if o != "unmeasured" and o != SAMPLE_COMPLEXITY_CLAIM[e]]
    if disagree:
        r.out(f"Where the sample-complexity comparison differs from the report ({', '.join(disagree)}), these differ too:", "")
    else:
        r.out("The setups differ from the report's in these ways, which any comparison with its figures should weigh:", "")
    r.out(
        "- **Environments and code.** Gymnasium MuJoCo `-v5` (the `mujoco` bindings) against the report's `-v1`",
        "  (mujoco-py); SB3's policies, initialization and `VecNormalize` against the report's TF1 baselines code.",
        "  The published numbers in the table of question 1 show how far returns move between versions and codes.",
        "- **The critic's updates.** The report's text takes the critic's Gauss-Newton matrix; here, as in",
        "  baselines' `acktr`, the critic's Gauss-Newton term enters the same K-FAC step and trust region as the",
        "  policy (`vf_fisher_coef` 1), so the critic gets 2 K-FAC steps per batch (ACKTR 1) where PPOSGD's gets",
        "  320 Adam steps. The continuous ACKTR code the report builds on (baselines' `old_acktr_cont`,",
        "  `shared/reference/kfac-facts.md`) fits the critic with a second K-FAC optimizer, 25 iterations per",
        "  batch. The report's discussion names value estimation as a place where K-FAC's large steps may hurt.",
    )
    shares = [
        x["clipped"] for (algo, _, _), x in steps.items() if algo in ("ppokfac", "acktr") and not math.isnan(x["clipped"])
    ]
    if shares:
        span = f"{max(shares):.0%}" if f"{min(shares):.0%}" == f"{max(shares):.0%}" else f"{min(shares):.0%}–{max(shares):.0%}"
        r.out(
            f"- **Which bound sets the step.** K-FAC's own KL clip (`kl_clip`) binds on {span} of the iterations",
            "  of the K-FAC runs that recorded it (per setting): "
            + (
                "at the η the rule settles on, the adaptive η alone sets the step."
                if max(shares) < 0.1
                else "the clip, not only the adaptive η, limits the step in some settings."
            ),
        )
    if kl_ratio is not None:
        r.out(
            f"- **How far each update goes.** The rule holds PPOKFAC's KL per update near δ = {DELTA} (the table",
            f"  above); PPOSGD's clipped epochs move the policy {kl_ratio:.1f} times as far per batch. With the same",
            "  samples, the larger policy change per batch can be what puts PPOSGD ahead where it is ahead; the",
            "  report does not give its PPOSGD's KL.",
        )
    _more_steps(r, steps)
    r.out(
        f"- **Seeds.** {MIN_SEEDS}–5 seeds per setting. A tie here is no evidence of equality: at 3 seeds Welch's",
        "  interval separates only differences that are large against the seeds' spread. The per-seed numbers",
        "  are in every table.",
        "",
    )


def _more_steps(r: Report, steps: dict[tuple[str, str, str], dict[str, float]]) -> None:
    """Question 3's runs, read for the step size: 8 epochs against 2 at the KL per update the rule holds."""
    parts, outcomes = [], []
    for e in ("Hopper-v5", "HalfCheetah-v5"):
        two, eight, sgd = r.get("ppokfac", e), r.get("ppokfac", e, "n_epochs_8"), r.get("pposgd", e)
        a, b = steps.get(("ppokfac", "default", e)), steps.get(("ppokfac", "n_epochs_8", e))
        result = compare(eight, two)
        if result == "unmeasured" or a is None or b is None or sgd is None:
            continue
        outcomes.append(result)
        parts.append(
            f"{e}: η {a['lr']:.2g} → {b['lr']:.2g}, KL per update {a['kl'] / DELTA:.2f} δ → {b['kl'] / DELTA:.2f} δ, "
            f"final return {np.mean(two.finals):.0f} → {np.mean(eight.finals):.0f} "
            f"({comparison_words(result, '8', '2')}; PPOSGD {np.mean(sgd.finals):.0f})"
        )
    if not parts:
        return
    if "better" in outcomes:
        reading = (
            "  At the same policy change per batch, the update is better taken in more, smaller steps, each with a fresh",
            "  gradient and curvature, and with 8 critic steps instead of 2 (the critic shares the step): how far an",
            "  update goes is not the whole difference.",
        )
    else:
        reading = (
            "  At the same policy change per batch, more, smaller steps are not clearly better here (a tie: at these",
            "  seeds no evidence either way).",
        )
    r.out(
        "- **More, smaller K-FAC steps.** With 8 epochs instead of 2, the rule lowers η and holds the KL per update",
        "  at δ (question 3's runs; second-half medians): " + "; ".join(parts) + ".",
        *reading,
    )


def second_half(setting: Setting, of: str) -> list[np.ndarray]:
    """Each seed's values of a per-iteration column over the second half of its run, NaNs dropped."""
    halves = []
    for c in setting.curves:
        values = getattr(c, of)
        values = values[len(values) // 2 :] if values is not None else np.array([])
        halves.append(values[np.isfinite(values)])
    return [h for h in halves if len(h)]


def lead_since(a: Setting, b: Setting) -> tuple[Setting, float | None]:
    """Which setting's mean curve is ahead at the end, and from which timestep on it stays ahead (None: throughout)."""
    start = max(max(c.timesteps[0] for c in s.curves) for s in (a, b))
    end = min(min(c.timesteps[-1] for c in s.curves) for s in (a, b))
    grid = np.linspace(start, end, 500)
    mean = {id(s): np.mean([np.interp(grid, c.timesteps, c.mean_return) for c in s.curves], axis=0) for s in (a, b)}
    ahead = mean[id(a)] > mean[id(b)]
    leader = a if ahead[-1] else b
    behind = np.flatnonzero(ahead != ahead[-1])
    return leader, float(grid[behind[-1] + 1]) if behind.size else None


def linear_schedule_start(setting: Setting) -> float | None:
    """The initial value of a setting's linear learning-rate schedule (rl-zoo3's ``lin_<value>``), None if it has none."""
    rates = {str(summary.get("hyperparams", {}).get("learning_rate", "")) for summary in setting.summaries}
    if len(rates) != 1 or not (rate := rates.pop()).startswith("lin_"):
        return None
    return float(rate.removeprefix("lin_"))


def run_delta(setting: Setting) -> float:
    """The trust-region radius δ the setting's runs adapted η to (the report's where a run has none: PPOSGD)."""
    deltas = set()
    for summary in setting.summaries:
        kwargs = summary.get("hyperparams", {}).get("adaptive_lr_kwargs") or {}
        if isinstance(kwargs, str):  # rl-zoo3 saves the hyperparameters as strings
            kwargs = ast.literal_eval(kwargs)
        delta = kwargs.get("delta", DELTA)
        if isinstance(delta, str):  # rl-zoo3's "lin_0.02": δ annealed over the run
            raise ValueError(
                f"{setting.algo} {setting.variant} on {setting.env}: δ {delta!r} is a schedule; "
                "the step-size table reads a constant δ"
            )
        deltas.add(float(delta))
    if len(deltas) > 1:
        raise ValueError(f"the seeds of {setting.algo} {setting.variant} on {setting.env} ran with different δ: {deltas}")
    return deltas.pop() if deltas else DELTA


def step_size_row(setting: Setting) -> dict[str, float] | None:
    """Second-half statistics of the step size, each seed's first, then the mean over seeds."""
    kls = second_half(setting, "kl")
    if not kls:
        return None
    lrs, scales = second_half(setting, "learning_rate"), second_half(setting, "trust_scale")
    delta = run_delta(setting)
    return {
        "seeds": len(kls),
        "delta": delta,
        "lr": float(np.mean([np.median(x) for x in lrs])) if lrs else math.nan,
        "kl": float(np.mean([np.median(x) for x in kls])),
        "above": float(np.mean([np.mean(x >= 2 * delta) for x in kls])),
        "below": float(np.mean([np.mean(x <= delta / 2) for x in kls])),
        "clipped": float(np.mean([np.mean(x < 1) for x in scales])) if scales else math.nan,
        "clipped_seeds": len(scales),
    }


def _step_size_section(r: Report, envs: list[str], steps: dict[tuple[str, str, str], dict[str, float]]) -> float | None:
    """The table of how far each update moved the policy; returns PPOSGD's KL over PPOKFAC's, the mean of the
    per-environment ratios over the environments where both were measured (None where there is none)."""
    r.out("## The step size at work", "")
    r.out(
        "How far one update (one batch) moves the policy: KL(π_old ‖ π_new), the mean over the batch, measured after",
        f"the whole update, the quantity the report's rule reads (δ = {DELTA}). K-FAC runs measure it themselves; for",
        "PPOSGD the harness measures the same thing around `train()` (PPOSGD runs finished before that was added",
        "have no KL and are not counted). Statistics over the second half of each run, each seed's first, then the",
        "mean over seeds; *KL clip binding* is the share of iterations whose last K-FAC step was scaled down by the",
        "trust region (ν < 1), with the number of seeds that recorded it where fewer did. δ is each setting's own",
        f"radius: the report's {DELTA} unless the setting names another; PPOSGD, which adapts nothing, is read",
        f"against {DELTA}.",
        "",
        "| env | setting | seeds | η (median) | KL per update (median) | KL ÷ δ | KL ≥ 2δ | KL ≤ δ/2 | KL clip binding |",
        "|---|---|---|---|---|---|---|---|---|",
    )
    order = envs + ["Humanoid-v5"]
    kl_of: dict[tuple[str, str], float] = {}
    for (algo, variant, env), row in sorted(
        ((k, v) for k, v in steps.items() if k[2] in order),
        key=lambda kv: (order.index(kv[0][2]), kv[0][1] != "default", kv[0]),
    ):
        setting = r.settings[algo, variant, env]
        if variant == "default":
            kl_of[algo, env] = row["kl"]
        clipped = "—" if math.isnan(row["clipped"]) else f"{row['clipped']:.0%}"
        if row["clipped_seeds"] not in (0, row["seeds"]):
            clipped += f" ({row['clipped_seeds']} seed{'s' if row['clipped_seeds'] > 1 else ''})"
        r.out(
            f"| {env} | {setting.label} | {row['seeds']} | {row['lr']:.2g} | {row['kl']:.2g} | "
            f"{row['kl'] / row['delta']:.2f} | {row['above']:.0%} | {row['below']:.0%} | {clipped} |"
        )
    r.out("")
    measured = [e for e in envs if any((a, "default", e) in steps for a in ("ppokfac", "acktr"))]
    _step_size_figure(r, measured[:2])
    both = [e for e in envs if ("ppokfac", e) in kl_of and ("pposgd", e) in kl_of]
    if not both:
        return None
    ratios = [kl_of["pposgd", e] / kl_of["ppokfac", e] for e in both]
    ratio = float(np.mean(ratios))
    each = ", ".join(f"{e} {x:.1f}" for e, x in zip(both, ratios))
    r.out(
        f"One PPOSGD update moves the policy {ratio:.1f} times as far (in KL) as one PPOKFAC update, the mean over the",
        f"environments where both were measured ({each}).",
        "",
    )
    return ratio


def _at(setting: Setting, finals: list[float]) -> Setting:
    return Setting(setting.algo, setting.variant, setting.env, setting.n_timesteps, finals, setting.curves, setting.summaries)


def _claim_verdict(r: Report, results: list[str], expected: str, what: str) -> None:
    if "unmeasured" in results:
        r.verdict("not measured yet", f"Fewer than {MIN_SEEDS} finished seeds for some setting.")
        return
    agree = sum(x == expected for x in results)
    ties = sum(x == "tie" for x in results)
    opposite = len(results) - agree - ties
    outcome = "reproduced" if agree == len(results) else "not reproduced" if agree == 0 else "partly reproduced"
    rest = ([f"{ties} tie{'s' if ties > 1 else ''}"] if ties else []) + ([f"{opposite} the other way"] if opposite else [])
    detail = ", ".join(rest)
    if ties:  # a tie at 3 seeds is no evidence against the claim either, which "not reproduced" alone would hide
        detail += "; a tie at these seeds is no evidence either way"
    r.verdict(outcome, f"{what} in {agree} of {len(results)} comparisons" + (f" ({detail})." if detail else "."))


def _time_figure(r: Report, settings: list[Setting]) -> None:
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for s in settings:
        for i, c in enumerate(s.curves):
            ax.plot(
                c.timesteps,
                c.train_time,
                color="C0" if s.algo == "ppokfac" else "C1",
                alpha=0.7,
                label=s.label if i == 0 else None,
            )
    ax.set_xlabel("timesteps")
    ax.set_ylabel("cumulative time in train() (s)")
    ax.set_title(f"HalfCheetah-v5, one thread ({platform.machine()})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    r.figures.mkdir(parents=True, exist_ok=True)
    fig.savefig(r.figures / "optimization_time.png", dpi=110)
    plt.close(fig)
    r.out("![optimization_time](results/optimization_time.png)", "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--out", type=Path, default=DOCS / "results.md")
    parser.add_argument("--sweep", type=Path, default=SWEEP, help="the sweep file whose settings the page reads")
    args = parser.parse_args()
    settings = load(args.results, {(run.algo, run.variant) for run in load_sweep(args.sweep, None)})
    write_report(settings, args.out)
    print(f"wrote {args.out} from {sum(s.n for s in settings.values())} runs")


if __name__ == "__main__":
    main()
