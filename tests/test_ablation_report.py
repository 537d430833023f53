"""The ablation page (benchmarks/ablation.py) and its pieces: measures read from whole curves (curves.py), Welch's
test and Holm's correction (judging.py), the screen's and the rounds' rules."""

from __future__ import annotations

import csv
import importlib
import json
import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats

from tests.test_benchmarks import _module

ablation = _module("ablation")
# the page's own imports: the same module objects, so that its rounds are the tests' rounds
rounds = importlib.import_module("ablation_rounds")
tables = importlib.import_module("ablation_tables")
curves = _module("curves")
judging = _module("judging")


def write_run(results: Path, algo: str, variant: str, env: str, seed: int, n_timesteps: int, level: float) -> None:
    """A run whose curve rises linearly from 0 to ``level`` over its length, one row per 2048 steps."""
    name = f"{algo}__{env}__{variant}__{n_timesteps // 1000}k__s{seed}"
    with open(results / f"{name}.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, ["timesteps", "mean_return"])
        writer.writeheader()
        for t in range(2048, n_timesteps + 2048, 2048):
            writer.writerow({"timesteps": t, "mean_return": level * t / n_timesteps})
    summary = dict(algo=algo, variant=variant, env=env, seed=seed, n_timesteps=n_timesteps, final_return=level)
    (results / f"{name}.json").write_text(json.dumps(summary))


def write_levels(results: Path, seeds: Iterable[int], levels: dict[tuple[str, str], float]) -> None:
    """1M-step runs of each (algorithm, variant) on every environment of the ablation, at ``level + seed``."""
    for env in rounds.ENVS:
        for seed in seeds:
            for (algo, variant), level in levels.items():
                write_run(results, algo, variant, env, seed, 1_000_000, level + seed)


def write_jittered(results: Path, levels: dict[tuple[str, str], tuple[float, int]]) -> None:
    """Runs of each (algorithm, variant) on every environment of the ablation, seeds 0-2 at ``level + seed - 1``, of
    the given length: ``levels`` maps each to (level, n_timesteps)."""
    for env in rounds.ENVS:
        for seed in range(3):
            for (algo, variant), (level, n_timesteps) in levels.items():
                write_run(results, algo, variant, env, seed, n_timesteps, level + seed - 1)


def test_measures_come_from_the_whole_curve():
    timesteps = np.arange(2048, 500_001 + 2048, 2048, dtype=float)
    curve = (timesteps, timesteps / 1000)  # return = thousands of steps
    m = curves.measures(curve, 500_000)
    assert m["auc"] == pytest.approx(np.mean(np.arange(10, 501, 10)))  # the grid every 10k steps
    assert m["half"] == pytest.approx(250.0)
    assert m["end"] == pytest.approx(500.0)
    # a 1M-step run read at 500k: its first half only
    longer = np.arange(2048, 1_000_001 + 2048, 2048, dtype=float)
    assert curves.measures((longer, longer / 1000), 500_000) == pytest.approx(m)


def test_holm_matches_the_textbook_step_down():
    # sorted: 0.005·4 = 0.02, 0.01·3 = 0.03, 0.03·2 = 0.06, max(0.04·1, 0.06) = 0.06
    assert judging.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert judging.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])


def test_welch_is_scipy_s_unequal_variance_test():
    a, b = np.array([1.0, 2.0, 4.0]), np.array([0.0, 0.5, 0.7, 0.2])
    difference, low, high, p = judging.welch(a, b)
    test = stats.ttest_ind(a, b, equal_var=False)
    assert difference == pytest.approx(a.mean() - b.mean())
    assert (low, high) == pytest.approx(tuple(test.confidence_interval(0.95)))
    assert p == pytest.approx(test.pvalue)


def test_the_page_ranks_variants_by_the_gap_they_close(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    for env in rounds.ENVS:
        for seed in range(3):
            jitter = seed - 1
            write_run(results, "pposgd", "default", env, seed, 1_000_000, 2000 + jitter)  # 1000 at 500k
            write_run(results, "ppokfac", "default", env, seed, 1_000_000, 1000 + jitter)  # 500 at 500k
            write_run(results, "ppokfac", "halfway", env, seed, 500_000, 750 + jitter)  # between the two
            write_run(results, "ppokfac", "worse", env, seed, 500_000, 250 + jitter)
            write_run(results, "ppokfac", "other_sweep", env, seed, 500_000, 5000)  # not in the ablation
    write_run(results, "ppokfac", "unfinished", "Hopper-v5", 0, 500_000, 900)
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text("groups:\n  g:\n    variants:\n      halfway: {}\n      worse: {}\n      unfinished: {}\n")
    out = tmp_path / "ablation.md"
    ablation.write_page(ablation.load(results, 500_000), 500_000, out, rounds.ablation_variants(sweep_file))
    page = out.read_text()
    assert "other_sweep" not in page
    ranking = page[page.index("## The screen's ranking") :]
    assert ranking.index("| halfway | 0.50 | 0.50 | 0.50 | 0.50 |") < ranking.index(
        "| worse | -0.50 | -0.50 | -0.50 | -0.50 |"
    )
    assert "Not ranked yet (fewer than 3 seeds on some environment): unfinished." in page
    assert (tmp_path / "ablation" / "hopper.png").is_file()


def test_the_non_inferiority_bound_is_welch_s_one_sided_interval_on_the_scaled_reference():
    a, b = np.array([10.0, 12.0, 11.0, 13.0, 9.0]), np.array([11.0, 12.5, 14.0, 12.0, 13.5])
    for reference, scale in ((b, 0.9), (-b, 1.1)):  # "at least 90% of the level": λ = 0.9, or 1.1 below zero
        mine = a if scale < 1 else -a
        scaled = scale * reference
        va, vb = mine.var(ddof=1) / len(mine), scaled.var(ddof=1) / len(scaled)
        df = (va + vb) ** 2 / (va**2 / (len(mine) - 1) + vb**2 / (len(scaled) - 1))  # Welch–Satterthwaite
        expected = mine.mean() - scaled.mean() - stats.t.ppf(1 - 0.01, df) * np.sqrt(va + vb)
        low, ok = judging.not_inferior(mine, reference, margin=0.1, alpha=0.01)
        assert low == pytest.approx(expected)
        assert ok == (expected > 0)
    assert judging.not_inferior(b + 100, b, margin=0.1, alpha=0.01)[1]
    assert not judging.not_inferior(a, b, margin=0.0, alpha=0.01)[1]


def test_the_second_stage_judges_each_environment_against_pposgd(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    levels = {"Reacher-v5": 3000.0, "Hopper-v5": 1000.0, "HalfCheetah-v5": 1999.0}  # ahead, behind, level
    for env, level in levels.items():
        for seed in range(5):
            jitter = (seed - 2) * 5.0
            write_run(results, "pposgd", "default", env, seed, 1_000_000, 2000 + jitter)
            write_run(results, "ppokfac", "default", env, seed, 1_000_000, 500 + jitter)
            write_run(results, "ppokfac", "candidate", env, seed, 1_000_000, level + jitter)
    for seed in range(3):
        write_run(results, "acktr", "candidate", "Hopper-v5", seed, 1_000_000, 2500 + seed)
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text(
        "groups:\n  final:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n      candidate: {}\n"
        "  final_acktr:\n    algos: [acktr]\n    n_timesteps: 1000000\n    variants:\n      candidate: {}\n"
    )
    assert rounds.final_settings(sweep_file) == {("ppokfac", "candidate"), ("acktr", "candidate")}
    assert rounds.ablation_variants(sweep_file) == set()  # the second stage is not in the screen's family
    out = tmp_path / "ablation.md"
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(settings, 500_000, out, set(), settings, rounds.final_settings(sweep_file))
    stage = out.read_text().split("## The second stage")[1]
    table = stage.split("### Against")[0]
    rows = {line.split(" | ")[0][2:]: line for line in table.splitlines() if "| candidate |" in line}
    assert rows["Reacher-v5"].count("**ahead**") == 2
    assert rows["Hopper-v5"].count("**behind**") == 2
    assert rows["HalfCheetah-v5"].count("**not inferior**") == 2
    # linear curves: R@250k is a quarter of the level
    assert "| Reacher-v5 | candidate | 5 | " in stage and " | 750 | 1500 | 3000 | " in rows["Reacher-v5"]
    against = stage.split("### Against the 0.2.0 defaults")[1].split("### ACKTR")[0]
    assert against.count(": ahead") == 6  # every level above the defaults' 500, in both measures
    acktr = stage.split("### ACKTR")[1]
    # the maximum of the mean curve of 2500, 2501, 2502 at its end; the published 2428 beside it
    assert "| Hopper-v5 | ACKTR candidate | 3 | 1263 | 2501 [" in acktr and "| 2501 | — | 2428 |" in acktr  # AUC: 0.505 x 2501
    assert (tmp_path / "ablation" / "final_hopper.png").is_file()
    # a comparison short of its seeds gets no verdict
    for seed in (3, 4):
        for suffix in (".json", ".csv"):
            (results / f"ppokfac__Reacher-v5__candidate__1000k__s{seed}{suffix}").unlink()
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(settings, 500_000, out, set(), settings, rounds.final_settings(sweep_file))
    stage = out.read_text().split("## The second stage")[1]
    table = stage.split("### Against")[0]
    rows = {line.split(" | ")[0][2:]: line for line in table.splitlines() if "| candidate |" in line}
    assert "needs 5 seeds" in rows["Reacher-v5"] and "**" not in rows["Reacher-v5"]


def test_a_seed_without_a_run_of_the_budget_s_length_counts_with_a_longer_one(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    write_run(results, "ppokfac", "v", "Hopper-v5", 0, 500_000, 1000)
    write_run(results, "ppokfac", "v", "Hopper-v5", 0, 1_000_000, 9999)  # seed 0 has its 500k run: not this one
    write_run(results, "ppokfac", "v", "Hopper-v5", 1, 1_000_000, 2000)  # read up to 500k: 1000 there
    runs = ablation.load(results, 500_000)[("ppokfac", "v", "Hopper-v5")]
    assert runs.seeds == [0, 1] and runs.lengths == [500_000, 1_000_000]
    assert ablation.per_seed(runs, 500_000, "end") == pytest.approx([1000, 1000], rel=1e-2)


def test_the_third_round_tests_changes_against_0_4_0_s_defaults_and_picks_by_its_rule(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    baseline = rounds.DEFAULTS_0_4[1]
    # AUC at 500k: PPOSGD 510, 0.4.0's defaults 255, "better" 510 (+255), "worse" 127.5 (−127.5)
    levels = {rounds.PPOSGD: (2000, 1_000_000), rounds.DEFAULTS_0_4: (1000, 1_000_000)}
    write_jittered(results, {**levels, ("ppokfac", "better"): (1000, 500_000), ("ppokfac", "worse"): (250, 500_000)})
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text(
        "groups:\n  screen:\n    n_timesteps: 500000\n    variants:\n      screened: {}\n"
        f"  {rounds.THIRD_ROUND_GROUP}:\n    n_timesteps: 500000\n    variants:\n      better: {{}}\n"
        "      worse: {}\n"
        f"  {rounds.FOURTH_ROUND.group}:\n    n_timesteps: 500000\n    variants:\n      later: {{}}\n"
    )
    assert rounds.ablation_variants(sweep_file) == {"screened"}  # each round is a family of its own
    assert rounds.round_variants(sweep_file, rounds.FOURTH_ROUND) == {"later"}
    assert rounds.round_variants(sweep_file, rounds.THIRD_ROUND) == {"better", "worse"}
    out = tmp_path / "ablation.md"
    # a later stage's seed of a change (a 1M-step run) stays out of the round's tests
    write_run(results, "ppokfac", "worse", "Hopper-v5", 3, 1_000_000, 99_999)
    settings = ablation.load(results, 500_000)
    ablation.write_page(
        settings,
        500_000,
        out,
        set(),
        rounds=[(rounds.THIRD_ROUND, rounds.round_variants(sweep_file, rounds.THIRD_ROUND))],
    )
    third = out.read_text().split("## The third round", 1)[1]
    # each change against 0.4.0's defaults, Holm's correction over the round's two changes
    auc = {v: curves.per_seed(settings[("ppokfac", v, "Hopper-v5")], 500_000, "auc") for v in ("better", "worse", baseline)}
    p_values = [judging.welch(auc[v], auc[baseline])[3] for v in ("better", "worse")]
    hopper = third.split("### Hopper-v5")[1].split("###")[0]
    row = next(line for line in hopper.splitlines() if line.startswith("| better |"))
    assert f"], {judging.holm(p_values)[0]:.2f} |" in row and "| 255 [" in row
    assert "| worse | 3 | 128 [" in hopper
    # ΔAUC / |PPOSGD's AUC|: 255 / 510 and −127.5 / 510, the mean over the environments beside them
    outcome = third.split("### The third round's outcome")[1]
    assert outcome.index("| better | 0.50 | 0.50 | 0.50 | 0.50 |") < outcome.index("| worse | -0.25 | -0.25 | -0.25 | -0.25 |")
    assert "**better** goes on" in outcome
    assert "| PPOKFAC 0.4.0 defaults (" in third and (tmp_path / "ablation" / "third_hopper.png").is_file()
    # a change short of its seeds: no outcome yet, and it still counts in the family (p = 1)
    for suffix in (".json", ".csv"):
        (results / f"ppokfac__Hopper-v5__worse__500k__s0{suffix}").unlink()
    settings = ablation.load(results, 500_000)
    ablation.write_page(settings, 500_000, out, set(), rounds=[(rounds.THIRD_ROUND, {"better", "worse"})])
    third = out.read_text().split("## The third round", 1)[1]
    assert "*(waiting for 3 seeds on every environment: worse)*" in third
    row = next(line for line in third.split("### Hopper-v5")[1].splitlines() if line.startswith("| better |"))
    assert f"], {judging.holm([p_values[0], 1.0])[0]:.2f} |" in row
    write_run(results, "ppokfac", "worse", "Hopper-v5", 0, 500_000, 250 - 1)
    # nothing ahead: none goes on
    for env in rounds.ENVS:
        for seed in range(3):
            for suffix in (".json", ".csv"):
                (results / f"ppokfac__{env}__better__500k__s{seed}{suffix}").unlink()
    sweep_file.write_text(
        f"groups:\n  {rounds.THIRD_ROUND_GROUP}:\n    n_timesteps: 500000\n    variants:\n      worse: {{}}\n"
    )
    ablation.write_page(ablation.load(results, 500_000), 500_000, out, set(), rounds=[(rounds.THIRD_ROUND, {"worse"})])
    assert "no change goes on" in out.read_text()


@pytest.mark.parametrize("rule", ["log_std", "log_std_step"])
def test_an_acktr_rule_takes_the_challenger_where_its_mean_auc_is_higher_on_more_environments(tmp_path, rule):
    results = tmp_path / "runs"
    results.mkdir()
    chosen = rounds.ACKTR_LOG_STD if rule == "log_std" else rounds.ACKTR_LOG_STD_STEP
    incumbent, challenger = chosen.incumbent, chosen.challenger
    levels = {"Hopper-v5": (2000, 2500), "Reacher-v5": (-8.0, -5.0), "InvertedDoublePendulum-v5": (9000, 1000)}
    for env, (with_incumbent, with_challenger) in levels.items():
        for seed in range(3):
            write_run(results, "acktr", incumbent, env, seed, 1_000_000, with_incumbent + seed)
            if not (env == "Hopper-v5" and seed == 2):
                write_run(results, "acktr", challenger, env, seed, 1_000_000, with_challenger + seed)
    settings = ablation.load(results, 1_000_000)
    assert "waits for 3 seeds" in "\n".join(tables.acktr_rule(settings, 1_000_000, chosen))
    write_run(results, "acktr", challenger, "Hopper-v5", 2, 1_000_000, 2502)
    text = "\n".join(tables.acktr_rule(ablation.load(results, 1_000_000), 1_000_000, chosen))
    assert f"ahead on\n2 of 3 (Hopper-v5, Reacher-v5), so the rule takes **`{challenger}`**" in text
    # later seeds of the challenger (an evaluated group's) leave the rule as it was
    for seed in range(3, 8):
        write_run(results, "acktr", challenger, "InvertedDoublePendulum-v5", seed, 1_000_000, 99_999)
    assert "\n".join(tables.acktr_rule(ablation.load(results, 1_000_000), 1_000_000, chosen)) == text
    # behind on two of three: the incumbent stays
    for seed in range(3):
        write_run(results, "acktr", challenger, "Reacher-v5", seed, 1_000_000, -50.0)
    text = "\n".join(tables.acktr_rule(ablation.load(results, 1_000_000), 1_000_000, chosen))
    assert f"ahead on\n1 of 3 (Hopper-v5), so the rule takes **`{incumbent}`**" in text


def test_an_acktr_rule_after_another_sets_its_challenger_against_the_earlier_rule_s_choice(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    first = rounds.AcktrRule("a", "b", "a and b", "b's runs", "b")
    second = rounds.AcktrRule(first, "c", "c alone", "c's runs", "c")
    levels = {"a": 1000, "b": 2000, "c": 1500}  # b beats a everywhere; c beats a but not b
    for variant, level in levels.items():
        for env in rounds.PUBLISHED_ACKTR:
            for seed in range(3 if variant != "b" else 2):
                write_run(results, "acktr", variant, env, seed, 1_000_000, level + seed)
    settings = ablation.load(results, 1_000_000)
    assert tables.acktr_choice(settings, 1_000_000, first) is None
    assert tables.acktr_rule(settings, 1_000_000, second)[0] == (
        "*(the rule between the choice above and `c` waits for the rule above)*"
    )
    for env in rounds.PUBLISHED_ACKTR:
        write_run(results, "acktr", "b", env, 2, 1_000_000, 2002)
    settings = ablation.load(results, 1_000_000)
    assert tables.acktr_choice(settings, 1_000_000, first) == "b"
    text = "\n".join(tables.acktr_rule(settings, 1_000_000, second))
    assert text.startswith("Between ACKTR's setting by the rule above (`b`) and c alone the rule")
    assert "c is ahead on\n0 of 3 (none), so the rule takes **`b`**" in text
    assert tables.acktr_choice(settings, 1_000_000, second) == "b"
    # c above b on two environments: c
    for env in list(rounds.PUBLISHED_ACKTR)[:2]:
        for seed in range(3):
            write_run(results, "acktr", "c", env, seed, 1_000_000, 3000 + seed)
    assert tables.acktr_choice(ablation.load(results, 1_000_000), 1_000_000, second) == "c"


def test_the_third_round_s_1m_stage_sets_the_default_by_its_rule(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    baseline = rounds.DEFAULTS_0_4[1]
    levels = {"Reacher-v5": 2100.0, "Hopper-v5": 1900.0, "HalfCheetah-v5": 2200.0}  # against 0.4.0's 2000
    for env, level in levels.items():
        for seed in range(5):
            jitter = (seed - 2) * 5.0
            write_run(results, "pposgd", "default", env, seed, 1_000_000, 2000 + jitter)
            write_run(results, "ppokfac", baseline, env, seed, 1_000_000, 2000 + jitter)
            write_run(results, "ppokfac", "choice", env, seed, 1_000_000, level + jitter)
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text(
        "groups:\n  final:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n"
        f"      {baseline}: {{}}\n"
        f"  {rounds.THIRD_ROUND_FINAL_GROUP}:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n"
        "      choice: {}\n"
    )
    # the stage is a family of its own: not among the second stage's candidates
    assert rounds.final_settings(sweep_file) == {("ppokfac", baseline)}
    assert rounds.stage_variants(sweep_file, rounds.THIRD_STAGE) == {"choice"}
    out = tmp_path / "ablation.md"
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(
        settings,
        500_000,
        out,
        set(),
        settings,
        rounds.final_settings(sweep_file),
        stages=[(rounds.THIRD_STAGE, {"choice"})],
    )
    stage = out.read_text().split("## The third round at 1M steps")[1]
    table = stage.split("### Against")[0]
    rows = {line.split(" | ")[0][2:]: line for line in table.splitlines() if "| choice |" in line}
    assert rows["Hopper-v5"].count("**behind**") == 2 and rows["HalfCheetah-v5"].count("**ahead**") == 2
    assert "| Hopper-v5 | PPOKFAC 0.4.0 defaults (" in table
    # Holm over this stage's 6 comparisons: Welch's p of the one on Reacher's AUC, times at most 6
    auc = {v: curves.per_seed(settings[("ppokfac", v, "Reacher-v5")], 1_000_000, "auc") for v in ("choice", baseline)}
    p_value = judging.welch(auc["choice"], auc[baseline])[3]
    against = stage.split("### Against 0.4.0's defaults")[1].split("###")[0]
    assert against.count(": ahead") == 4 and against.count(": behind") == 2
    assert p_value < 1e-3 and "| Reacher-v5 | choice | 50.5 [" in against  # AUC: 0.505 x 100
    outcome = stage.split("### The rule's outcome")[1]
    assert "on 2 of 3 environments (Reacher-v5, HalfCheetah-v5)" in outcome and "default is **`choice`**" in outcome
    assert (tmp_path / "ablation" / "over_0_4_hopper.png").is_file()
    # ahead on 1 of 3: 0.4.0's defaults stay
    for seed in range(5):
        write_run(results, "ppokfac", "choice", "Reacher-v5", seed, 1_000_000, 1900 + (seed - 2) * 5.0)
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(settings, 500_000, out, set(), settings, set(), stages=[(rounds.THIRD_STAGE, {"choice"})])
    outcome = out.read_text().split("### The rule's outcome")[1]
    assert f"on 1 of 3 environments (HalfCheetah-v5): by this stage's rule, PPOKFAC's default is **`{baseline}`**" in outcome
    # a seed short: no outcome
    for suffix in (".json", ".csv"):
        (results / f"ppokfac__Hopper-v5__choice__1000k__s4{suffix}").unlink()
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(settings, 500_000, out, set(), settings, set(), stages=[(rounds.THIRD_STAGE, {"choice"})])
    assert "*(`choice`: waiting for 5 seeds on every environment)*" in out.read_text()


def test_the_acktr_table_reads_the_td3_paper_s_measure_on_the_evaluated_seeds(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    peaks = {0: 3000.0, 1: 1000.0, 2: 6000.0}  # each seed's best evaluation, at 500k, 1M and 1.5M
    for seed, peak in peaks.items():
        write_run(results, "acktr", "candidate", "Hopper-v5", seed, 1_000_000, 2000)
        with open(results / f"acktr__Hopper-v5__candidate__1000k__s{seed}.eval.csv", "w", newline="") as file:
            writer = csv.DictWriter(file, ["due", "timesteps", "mean_return", "std_return", "episodes"])
            writer.writeheader()
            for due in range(500_000, 1_500_001, 500_000):
                value = peak if due == 500_000 * (seed + 1) else 0.0
                writer.writerow(dict(due=due, timesteps=due + 1024, mean_return=value, std_return=0, episodes=10))
    write_run(results, "acktr", "candidate", "Hopper-v5", 3, 1_000_000, 2000)  # a seed not evaluated: left out
    runs = ablation.load(results, 1_000_000)[("acktr", "candidate", "Hopper-v5")]
    # mean over the 3 evaluated seeds: 1000 at 500k, 333 at 1M, and 2000 at 1.5M, past a budget of 1M
    assert curves.max_average_evaluation(runs, 1_000_000) == (pytest.approx(1000.0), 3)
    assert curves.max_average_evaluation(runs, 1_500_000) == (pytest.approx(2000.0), 3)
    lines = tables.acktr_rows(ablation.load(results, 1_000_000), {("acktr", "candidate")}, 1_000_000)
    row = next(line for line in lines if "| ACKTR candidate |" in line)
    assert row.startswith("| Hopper-v5 | ACKTR candidate | 4 |") and row.endswith("| 2000 | 1000 (3 seeds) | 2428 |")
    # no seed evaluated: no such measure
    for seed in peaks:
        (results / f"acktr__Hopper-v5__candidate__1000k__s{seed}.eval.csv").unlink()
    assert curves.max_average_evaluation(ablation.load(results, 1_000_000)[("acktr", "candidate", "Hopper-v5")], 10**6) is None


def test_kl_quartiles_pool_every_seed_s_updates_in_the_window(tmp_path):
    rng = np.random.default_rng(0)
    kls = {seed: rng.lognormal(-4, 0.5, size=300) for seed in range(3)}
    for seed, values in kls.items():
        name = f"pposgd__Reacher-v5__default__600k__s{seed}"
        with open(tmp_path / f"{name}.csv", "w", newline="") as file:
            writer = csv.DictWriter(file, ["timesteps", "mean_return", "kl"])
            writer.writeheader()
            for i, kl in enumerate(values, start=1):
                writer.writerow({"timesteps": 2000 * i, "mean_return": -10.0, "kl": kl})
        summary = dict(algo="pposgd", variant="default", env="Reacher-v5", seed=seed, n_timesteps=600_000, final_return=-10)
        (tmp_path / f"{name}.json").write_text(json.dumps(summary))
    runs = curves.load(tmp_path, 500_000)[("pposgd", "default", "Reacher-v5")]
    # (200k, 500k]: updates 101..250 of each seed, read up to 500k although the runs are longer
    pooled = np.concatenate([values[100:250] for values in kls.values()])
    assert curves.kl_quartiles(runs, 200_000, 500_000) == pytest.approx(tuple(np.percentile(pooled, [25, 50, 75])))
    assert curves.kl_quartiles(runs.only({1}), 200_000, 500_000) == pytest.approx(
        tuple(np.percentile(kls[1][100:250], [25, 50, 75]))
    )
    assert curves.kl_quartiles(runs, 700_000, 800_000) is None


def test_a_round_at_1m_steps_reads_its_runs_to_1m_and_stays_out_of_the_second_stage(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    # AUC over 1M: 0.4.0's defaults 505, annealed 1010 (+505)
    write_levels(results, range(3), {("pposgd", "default"): 2000, rounds.DEFAULTS_0_4: 1000, ("ppokfac", "annealed"): 2000})
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text(
        "groups:\n  final:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n      candidate: {}\n"
        f"  {rounds.FIFTH_ROUND.group}:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n"
        "    variants:\n      annealed: {}\n"
    )
    assert rounds.final_settings(sweep_file) == {("ppokfac", "candidate")}
    out = tmp_path / "ablation.md"
    ablation.write_page(
        ablation.load(results, 500_000),
        500_000,
        out,
        set(),
        final=ablation.load(results, 1_000_000),
        rounds=[(rounds.FIFTH_ROUND, rounds.round_variants(sweep_file, rounds.FIFTH_ROUND))],
    )
    fifth = out.read_text().split("## The fifth round", 1)[1]
    assert "1M steps × 3 seeds" in fifth.splitlines()[0]
    # read to 1M: AUC 0.505 · 2001 = 1011 against 0.505 · 1001 = 506 (read to 500k: 0.255 · 2001 = 510 against 255);
    # ΔAUC / PPOSGD's AUC: 505 / 1011
    assert "| annealed | 3 | 1011 [" in fifth and "| 505 [" in fifth
    assert "| annealed | 0.50 | 0.50 | 0.50 | 0.50 |" in fifth and "**annealed** goes on" in fifth


def test_a_diagnosis_reads_the_critic_s_median_explained_variance_and_the_final_std(tmp_path):
    path = tmp_path / "ppokfac__Hopper-v5__default__150k__s0.csv"
    explained = [-0.5, 0.1, 0.2, 0.3, 0.4, 0.9, 0.6, 0.7]  # the first 5 left out: the median of 0.9, 0.6, 0.7
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, ["timesteps", "mean_return", "policy_std", "explained_variance"])
        writer.writeheader()
        for i, ev in enumerate(explained, start=1):
            writer.writerow(
                {"timesteps": 2048 * i, "mean_return": 100.0 * i, "policy_std": 1 - 0.01 * i, "explained_variance": ev}
            )
    assert curves.critic_and_std(path) == "EV 0.70, std 0.92, return 800"
    assert curves.critic_and_std(tmp_path / "missing.csv") == "(no run)"
    with open(path, "w", newline="") as file:
        file.write("timesteps,mean_return,policy_std,explained_variance\n2048,1,0.9,0.5\n")
    assert curves.critic_and_std(path) == "(the run has 1 updates)"
    with open(path, "w", newline="") as file:  # a run from before the column
        file.write("timesteps,mean_return,policy_std\n2048,1,0.9\n")
    assert curves.critic_and_std(path) == "(the run has no explained_variance column)"


def test_the_std_s_share_of_the_kl_sums_a_run_s_first_updates(tmp_path):
    path = tmp_path / "ppokfac__Reacher-v5__default__100k__s0.csv"
    rows = [(0.010, 0.001, 0.9), (0.020, 0.004, 0.8), (0.030, 0.010, 0.7), (0.5, 0.5, 0.1)]
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, ["timesteps", "kl", "kl_std", "policy_std"])
        writer.writeheader()
        for i, (kl, kl_std, std) in enumerate(rows, start=1):
            writer.writerow({"timesteps": 2048 * i, "kl": kl, "kl_std": kl_std, "policy_std": std})
    # the first 3 updates: (0.001 + 0.004 + 0.010) / (0.01 + 0.02 + 0.03) = 0.25, the std after the third
    assert curves.std_share(path, 3) == "0.25 (std 0.70 after them)"
    assert curves.std_share(path, 5) == "(the run has 4 of the 5 updates)"
    assert curves.std_share(tmp_path / "missing.csv", 3) == "(no run)"
    with open(path, "w", newline="") as file:  # a K-FAC update that took no step has neither
        file.write("timesteps,kl,kl_std,policy_std\n2048,0.01,0.002,0.9\n4096,,,0.9\n6144,0.03,0.002,0.8\n")
    assert curves.std_share(path, 3) == "0.10 (std 0.80 after them)"
    with open(path, "w", newline="") as file:  # a run from before the column
        file.write("timesteps,kl,policy_std\n2048,0.01,0.9\n")
    assert curves.std_share(path, 1) == "(the run has no kl_std column)"


def _diagnosis_runs(*sweeps: str) -> set[str]:
    """The names of the runs of diagnosis sweeps."""
    names = set()
    for sweep in sweeps:
        groups = yaml.safe_load((rounds.ROOT / "benchmarks" / "sweeps" / sweep).read_text())["groups"]
        names |= {
            f"{algo}__{env}__{variant}__{group['n_timesteps'] // 1000}k__s{seed}"
            for group in groups.values()
            for algo in group["algos"]
            for env in group["envs"]
            for variant in group.get("variants", {"default": {}})
            for seed in group["seeds"]
        }
    return names


def test_the_sixth_round_quotes_the_kl_split_diagnosis_s_runs(monkeypatch):
    read: list[str] = []
    monkeypatch.setattr(rounds, "std_share", lambda path, updates: read.append(path.stem) or "x")
    rounds.SIXTH_ROUND.facts({})
    assert sorted(read) == sorted(_diagnosis_runs("diagnose_kl_split.yml"))


def test_the_seventh_round_quotes_runs_of_its_two_diagnoses(monkeypatch):
    read: list[str] = []
    monkeypatch.setattr(rounds, "critic_and_std", lambda path: read.append(path.stem) or "x")
    rounds.SEVENTH_ROUND.facts({})
    assert len(read) == len(set(read)) == 10
    assert set(read) <= _diagnosis_runs("diagnose_critic.yml", "diagnose_log_std_step.yml")


@pytest.mark.parametrize("round_", rounds.ROUNDS, ids=lambda r: r.ordinal)
def test_every_figure_a_round_s_intro_quotes_is_read_from_the_runs(round_):
    quoted = {name for line in round_.intro for name in re.findall(r"\{(\w+)\}", line)} - {"budget"}
    assert quoted <= set(round_.facts({}))


@pytest.mark.parametrize(
    ("stage", "next_heading"),
    [
        (rounds.FOURTH_STAGE, "## The fifth round:"),
        (rounds.SIXTH_STAGE, "## PPOKFAC's default, from the stages"),
        (rounds.SEVENTH_STAGE, "## PPOKFAC's default, from the stages"),
        (rounds.EIGHTH_STAGE, "## PPOKFAC's default over 0.6.0's, from the stages"),
        (rounds.ELEVENTH_STAGE, "## PPOKFAC's default over 0.6.0's, from the stages"),
        (rounds.TWELFTH_STAGE, "## PPOKFAC's default over 0.7.0's, from the stages"),
    ],
    ids=["fourth", "sixth", "seventh", "eighth", "eleventh", "twelfth"],
)
def test_a_round_s_1m_stage_follows_its_round_and_stays_out_of_the_second_stage(stage, next_heading, tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    levels = {("pposgd", "default"): 2000, stage.incumbent.setting: 1000, ("ppokfac", "chosen"): 1500}
    write_levels(results, range(5), levels)
    sweep_file = tmp_path / "ablation.yml"
    sweep_file.write_text(
        "groups:\n  final:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n      candidate: {}\n"
        f"  {stage.group}:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n      chosen: {{}}\n"
        f"  {stage.after.group}:\n    algos: [ppokfac]\n    n_timesteps: 500000\n    variants:\n      chosen: {{}}\n"
        f"  {rounds.FIFTH_ROUND.group}:\n    algos: [ppokfac]\n    n_timesteps: 1000000\n    variants:\n      lin: {{}}\n"
    )
    assert rounds.final_settings(sweep_file) == {("ppokfac", "candidate")}
    assert rounds.stage_variants(sweep_file, stage) == {"chosen"}
    out = tmp_path / "ablation.md"
    shown = [(r, rounds.round_variants(sweep_file, r)) for r in rounds.ROUNDS if r in (stage.after, rounds.FIFTH_ROUND)]
    stages = [(s, rounds.stage_variants(sweep_file, s)) for s in rounds.STAGES]
    settings = ablation.load(results, 1_000_000)
    ablation.write_page(settings, 500_000, out, set(), settings, set(), shown, stages)
    page = out.read_text()
    # between its round and the next section, with the group it ran in and figures of its own
    ordinal = stage.after.ordinal
    heading = f"## The {ordinal} round at 1M steps"
    assert page.index(f"## The {ordinal} round:") < page.index(heading) < page.index(next_heading)
    section = " ".join(page.split(heading)[1].split(next_heading)[0].split())  # a paragraph's line breaks aside
    assert f"group `{stage.group}`" in section and "as the third round's 1M stage" in section
    assert "on 3 of 3 environments" in section and "default is **`chosen`**" in section
    assert (tmp_path / "ablation" / f"{stage.figures}_hopper.png").is_file()
    # no runs named for the other stages: no sections of theirs
    assert [line for line in page.splitlines() if line.startswith("## ") and "round at 1M" in line] == [f"{heading} × 5 seeds"]
    # the rule between stages only for the defaults this stage is set against
    assert [line for line in page.splitlines() if line.startswith("## PPOKFAC's default")] == [stage.incumbent.heading]


def test_stages_over_0_6_are_set_against_0_6_s_defaults_and_ranked_apart_from_those_over_0_4(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    # the seventh stage's candidate became 0.6.0's defaults; "over6" is ahead of 0.4.0's defaults, behind 0.6.0's
    sixth = rounds.DEFAULTS_0_6[1]
    levels = {rounds.PPOSGD: 2000, rounds.DEFAULTS_0_4: 1000, rounds.DEFAULTS_0_6: 1500, ("ppokfac", "over6"): 1200}
    write_levels(results, range(5), levels)
    settings = ablation.load(results, 1_000_000)
    out = tmp_path / "ablation.md"
    stages = [(rounds.SEVENTH_STAGE, {sixth}), (rounds.EIGHTH_STAGE, {"over6"})]
    ablation.write_page(settings, 500_000, out, set(), settings, set(), stages=stages)
    page = out.read_text()
    over_0_4 = page.split("## PPOKFAC's default, from the stages")[1].split("## PPOKFAC's default over 0.6.0's")[0]
    over_0_6 = page.split("## PPOKFAC's default over 0.6.0's, from the stages")[1].split("## How to replicate")[0]
    assert "`over6`" not in over_0_4 and f"PPOKFAC's default is **`{sixth}`**." in over_0_4
    rows = [line for line in over_0_6.splitlines() if line.startswith("| final_over_0_6 |")]
    # (1200 − 1500 + the same seeds' offsets) / 2002, the mean AUC of a linear rise being about half its level
    change = np.mean(
        [
            (
                np.mean(curves.per_seed(settings[("ppokfac", "over6", env)], 1_000_000, "auc"))
                - np.mean(curves.per_seed(settings[(*rounds.DEFAULTS_0_6, env)], 1_000_000, "auc"))
            )
            / abs(np.mean(curves.per_seed(settings[(*rounds.PPOSGD, env)], 1_000_000, "auc")))
            for env in rounds.ENVS
        ]
    )
    assert change < 0
    assert rows == [f"| final_over_0_6 | `over6` | 0 of 3 (none) | {change:.2f} | loses |"]
    assert f"No decided candidate wins: PPOKFAC's default stays **`{sixth}`**." in over_0_6
    # the stage's own section counts against 0.6.0's defaults too
    stage = page.split("## The eighth round at 1M steps")[1].split("## PPOKFAC's default")[0]
    assert "### Against 0.6.0's defaults" in stage and "above 0.6.0's defaults' on 0 of 3 environments" in stage


def _write_stage_levels(results, pposgd, defaults, levels):
    """5 seeds at 1M steps per environment (Reacher, Hopper, HalfCheetah): PPOSGD, 0.4.0's defaults and each variant at
    its level, seed s at level + s."""
    for i, env in enumerate(rounds.ENVS):
        for seed in range(5):
            write_run(results, "pposgd", "default", env, seed, 1_000_000, pposgd[i] + seed)
            write_run(results, *rounds.DEFAULTS_0_4, env, seed, 1_000_000, defaults[i] + seed)
            for variant, level in levels.items():
                write_run(results, "ppokfac", variant, env, seed, 1_000_000, level[i] + seed)


def test_of_stages_whose_candidates_win_the_default_is_the_one_with_the_largest_mean_relative_change(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    # levels per environment (Reacher, Hopper, HalfCheetah). PPOSGD's differ by environment and one is negative, so that
    # ΔAUC / |PPOSGD's AUC| ranks "broad" first, where plain ΔAUC, the gap closed, or the ratio without abs() would
    # rank "narrow" first; and "broad" is neither the first nor the last stage's
    pposgd, defaults = (-200, 4000, 1000), (-1000, 1000, 500)
    levels = {
        "narrow": (-1100, 3000, 900),  # ahead on Hopper and HalfCheetah
        "broad": (-800, 1400, 700),  # ahead on all three
        "third": (-950, 1100, 400),  # ahead on Reacher and Hopper
        "behind": (-1100, 900, 400),
    }
    _write_stage_levels(results, pposgd, defaults, levels)
    settings = ablation.load(results, 1_000_000)

    def mean_change(variant: str) -> float:  # (AUC − 0.4.0's) / |PPOSGD's|, averaged over the environments, by hand
        auc = {
            (v, env): np.mean(curves.per_seed(settings[(a, v, env)], 1_000_000, "auc"))
            for a, v in (("ppokfac", variant), rounds.DEFAULTS_0_4, rounds.PPOSGD)
            for env in rounds.ENVS
        }
        base, reference = rounds.DEFAULTS_0_4[1], rounds.PPOSGD[1]
        return float(np.mean([(auc[(variant, e)] - auc[(base, e)]) / abs(auc[(reference, e)]) for e in rounds.ENVS]))

    assert mean_change("broad") > mean_change("narrow") > mean_change("third") > 0
    out = tmp_path / "ablation.md"
    stages = [
        (rounds.FOURTH_STAGE, {"narrow"}),
        (rounds.SIXTH_STAGE, {"broad"}),
        (rounds.SEVENTH_STAGE, {"third"}),
        (rounds.THIRD_STAGE, {"behind"}),
    ]
    ablation.write_page(settings, 500_000, out, set(), settings, set(), stages=stages)
    section = out.read_text().split("## PPOKFAC's default, from the stages")[1].split("## How to replicate")[0]
    rows = {line.split(" | ")[1]: line for line in section.splitlines() if line.startswith("| final")}
    assert "3 of 3" in rows["`broad`"] and f"| {mean_change('broad'):.2f} | wins |" in rows["`broad`"]
    assert "2 of 3 (Hopper-v5, HalfCheetah-v5)" in rows["`narrow`"] and rows["`narrow`"].endswith("| wins |")
    assert "2 of 3 (Reacher-v5, Hopper-v5)" in rows["`third`"] and rows["`third`"].endswith("| wins |")
    assert "0 of 3 (none)" in rows["`behind`"] and rows["`behind`"].endswith("| loses |")
    assert "PPOKFAC's default is **`broad`**." in section

    def section_without(run: str) -> str:  # the section once ``run``'s files are gone
        for suffix in (".json", ".csv"):
            (results / f"{run}__1000k__s4{suffix}").unlink()
        return "\n".join(ablation.defaults_section(ablation.load(results, 1_000_000), stages, 1_000_000))

    # without the broad candidate's Hopper seed 4 its stage waits: of the decided, the narrow one is the default so far
    section = section_without("ppokfac__Hopper-v5__broad")
    assert "*(waiting for 5 seeds)*" in section
    assert "PPOKFAC's default is **`narrow`** so far (1 candidate(s) wait for runs)." in section
    # PPOSGD a seed short: no candidate is ranked, and 0.4.0's defaults stay
    section = section_without("pposgd__Reacher-v5__default")
    assert section.count("*(PPOSGD: fewer than 5 seeds)*") == 3
    assert f"stays **`{rounds.DEFAULTS_0_4[1]}`** so far (4 candidate(s) wait for runs)" in section


def test_the_eighth_round_quotes_the_window_means_kls_and_batch_size_runs_from_the_runs():
    from curves import Runs

    steps = np.arange(0, 1_000_001, 2048, dtype=float)

    def runs(algo, variant, env, level, kl=0.0, seeds=(0, 1)):
        # seeds 0 and 1: returns level ± 1, linear in the steps, KLs kl and 2·kl; a third seed far off
        offsets = {0: -1.0, 1: 1.0, 2: 1000.0}
        curves = [(steps, level + offsets[seed] + steps / 1e5) for seed in seeds]
        kls = [(steps, np.full_like(steps, kl * (1.0 + seed))) for seed in seeds]
        n = len(seeds)
        unevaluated = [(np.array([]), np.array([]))] * n
        return Runs(algo, variant, env, list(seeds), [1_000_000] * n, curves, [(steps, steps)] * n, unevaluated, kls)

    settings = {}
    for env, (mine, sgd) in {"Reacher-v5": (-20.0, -10.0), "Hopper-v5": (1000.0, 1500.0)}.items():
        settings[(*rounds.DEFAULTS_0_6, env)] = runs(*rounds.DEFAULTS_0_6, env, mine, kl=0.01)
        settings[(*rounds.PPOSGD, env)] = runs(*rounds.PPOSGD, env, sgd, kl=0.02)
    for env in ("Hopper-v5", "HalfCheetah-v5"):
        settings[("ppokfac", "n_steps_1024", env)] = runs("ppokfac", "n_steps_1024", env, 300.0)
        # the report's 2048 steps on a seed more: left out, as the seeds differ
        settings[("ppokfac", "default", env)] = runs("ppokfac", "default", env, 100.0, seeds=(0, 1, 2))
    facts = rounds.EIGHTH_ROUND.facts(settings)
    # the window 100k-500k: the mean of level + t/1e5 over t = 100k, 110k, ..., 500k is level + 3
    assert facts["return_reacher"] == "-17.0 against PPOSGD's -7.0"
    assert facts["return_hopper"] == "1003 against PPOSGD's 1503"
    # the median of the two seeds' KLs pooled: between kl and 2·kl, the midpoint of equal counts
    assert facts["kl_reacher"] == facts["kl_hopper"] == "0.0150, PPOSGD's 0.0300"
    # AUC over 500k: the mean of level + t/1e5 over the grid 10k, 20k, ..., 500k is level + 2.55
    assert facts["batch_hopper"] == facts["batch_halfcheetah"] == "303 against 103, 2 seeds"


def test_a_round_with_a_train_time_bound_admits_only_the_changes_measured_within_it(tmp_path):
    import dataclasses

    results = tmp_path / "runs"
    results.mkdir()
    # PPOSGD's AUC 510 at 500k, 0.6.0's defaults' 255; "fast" +127.5, "slow" +255 (the larger mean ΔAUC / PPOSGD's)
    levels = {rounds.PPOSGD: (2000, 1_000_000), rounds.DEFAULTS_0_6: (1000, 1_000_000)}
    write_jittered(results, {**levels, ("ppokfac", "slow"): (1000, 500_000), ("ppokfac", "fast"): (750, 500_000)})
    settings = ablation.load(results, 500_000)

    def outcome(ratios: dict[str, float]) -> str:
        round_ = dataclasses.replace(rounds.NINTH_ROUND, train_time_ratios=ratios)
        out = tmp_path / "ablation.md"
        ablation.write_page(settings, 500_000, out, set(), rounds=[(round_, {"slow", "fast"})])
        section = out.read_text().split("### The ninth round's outcome")[1]
        assert "| slow | 0.50 | 0.50 | 0.50 | 0.50 |" in section and "| fast | 0.25 | 0.25 | 0.25 | 0.25 |" in section
        return section.split("\n\n")[2]

    assert outcome({"slow": 0.10}) == "*(waiting for the `train()` benchmark of fast)*"
    assert outcome({"slow": 0.10, "fast": 0.05}) == (
        "**slow**'s mean over the three environments is 0.500, above 0: by the rule, **slow** goes on to the 1M-step,"
        " 5-seed stage."
    )
    # over the bound: the faster change goes on although its mean is smaller
    assert outcome({"slow": 0.16, "fast": 0.15}) == (
        "**fast**'s mean over the three environments is 0.250, above 0: by the rule, **fast** goes on to the 1M-step,"
        " 5-seed stage."
    )
    assert outcome({"slow": 0.2, "fast": 0.3}).startswith("By the rule, no change goes on: none stays within 0.15")


def test_the_tenth_round_quotes_the_eighth_and_ninth_rounds_outcome_tables(tmp_path):
    """The tenth round's intro gives each choice's ΔAUC / |PPOSGD's AUC| per environment as that round's outcome table
    has it: on the round's seeds, not those of the choice's later 1M-step stage."""
    results = tmp_path / "runs"
    results.mkdir()
    eighth, ninth = rounds.EIGHTH_CHOICE[1], rounds.NINTH_CHOICE[1]
    levels = {
        "Reacher-v5": (-20.0, -10.0, -18.0, -12.0),
        "Hopper-v5": (2000, 1000, 1600, 1100),
        "HalfCheetah-v5": (1500, 900, 1400, 1000),
    }
    for env, (sgd, base, with_eighth, with_ninth) in levels.items():
        for seed in range(5):
            write_run(results, "pposgd", "default", env, seed, 1_000_000, sgd + seed)
            write_run(results, "ppokfac", rounds.DEFAULTS_0_6[1], env, seed, 1_000_000, base + seed)
        for seed in range(3):
            write_run(results, "ppokfac", eighth, env, seed, 500_000, with_eighth + 2 * seed)
            write_run(results, "ppokfac", ninth, env, seed, 500_000, with_ninth - seed)
        for seed in (3, 4):  # the eighth's 1M-step stage: not the round's seeds
            write_run(results, "ppokfac", eighth, env, seed, 1_000_000, 10 * with_eighth)
    settings = ablation.load(results, 500_000)
    facts = rounds.TENTH_ROUND.facts(settings)
    for round_, variant, key in ((rounds.EIGHTH_ROUND, eighth, "eighth"), (rounds.NINTH_ROUND, ninth, "ninth")):
        out = tmp_path / "ablation.md"
        ablation.write_page(settings, 500_000, out, set(), rounds=[(round_, {variant})])
        outcome = out.read_text().split(f"### The {round_.ordinal} round's outcome")[1]
        row = next(line for line in outcome.splitlines() if line.startswith(f"| {variant} |"))
        cells = row.strip("|").split("|")[1:4]
        assert facts[key] == ", ".join(f"{env.split('-')[0]} {c.strip()}" for env, c in zip(rounds.ENVS, cells))
    # by hand, Reacher: a curve rising to its level over its length averages 0.51 of it over 500k steps, a 1M-step
    # curve 0.255; the seeds' mean level is the level + 2
    assert facts["eighth"].startswith(f"Reacher {((-18.0 + 2) * 0.51 - (-10.0 + 2) * 0.255) / abs((-20.0 + 2) * 0.255):.2f}")


def test_a_round_with_rivals_sends_a_change_on_only_where_it_is_ahead_of_each_rival(tmp_path):
    import dataclasses

    results = tmp_path / "runs"
    results.mkdir()
    # PPOSGD's AUC 510 at 500k, 0.6.0's defaults' 255; "both" +255 (mean ΔAUC / PPOSGD's 0.50 on each environment)
    levels = {rounds.PPOSGD: (2000, 1_000_000), rounds.DEFAULTS_0_6: (1000, 1_000_000), ("ppokfac", "both"): (1000, 500_000)}
    write_jittered(results, {**levels, ("ppokfac", "weak"): (750, 500_000)})
    for env in rounds.ENVS:  # "strong" has two seeds so far
        for seed in range(2):
            write_run(results, "ppokfac", "strong", env, seed, 500_000, 1250 + seed - 1)

    def outcome(rivals: tuple[tuple[str, str], ...]) -> str:
        round_ = dataclasses.replace(rounds.TENTH_ROUND, train_time_ratios={"both": 0.1}, rivals=rivals)
        out = tmp_path / "ablation.md"
        ablation.write_page(ablation.load(results, 500_000), 500_000, out, set(), rounds=[(round_, {"both"})])
        return out.read_text().split("### The tenth round's outcome")[1].split("\n\n", 2)[2].split("\n\n## ")[0]

    assert outcome(()) == (
        "**both**'s mean over the three environments is 0.500, above 0: by the rule, **both** goes on to the 1M-step,"
        " 5-seed stage."
    )
    weak = (
        "The means over the three environments, on the same seeds: **both** 0.500; the rivals `weak` 0.250.\n\n"
        "By the rule, **both** goes on to the 1M-step, 5-seed stage."
    )
    assert outcome((("ppokfac", "weak"),)) == weak
    assert outcome((("ppokfac", "weak"), ("ppokfac", "strong"))).startswith(
        "*(waiting for 3 seeds on every environment of the rival(s): strong)*"
    )
    for env in rounds.ENVS:
        write_run(results, "ppokfac", "strong", env, 2, 500_000, 1250 + 1)
        write_run(results, "ppokfac", "strong", env, 3, 500_000, -10_000)  # a later stage's seed: left out
    assert outcome((("ppokfac", "weak"), ("ppokfac", "strong"))) == (
        "The means over the three environments, on the same seeds: **both** 0.500; the rivals `strong` 0.750; "
        "`weak` 0.250.\n\n"
        "By the rule, no change goes on: **both** is not ahead of every rival in the mean."
    )


def test_acktr_s_adam_critic_rule_names_the_log_std_rule_s_choice_as_its_incumbent(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    step, adam = rounds.ACKTR_LOG_STD_STEP, rounds.ACKTR_ADAM_CRITIC
    levels = {step.incumbent: 1000, step.challenger: 900, adam.challenger: 1100}  # the exact block stays; Adam ahead
    for variant, level in levels.items():
        for env in rounds.PUBLISHED_ACKTR:
            for seed in range(3):
                write_run(results, "acktr", variant, env, seed, 1_000_000, level + seed)
    text = "\n".join(tables.acktr_rule(ablation.load(results, 1_000_000), 1_000_000, adam))
    assert text.startswith(f"Between ACKTR's setting by the rule above (`{step.incumbent}`) and the critic fitted by Adam")
    assert "the critic fitted by Adam is ahead on\n3 of 3 (" in text and text.endswith(f"**`{adam.challenger}`**.\n")


def test_the_eleventh_round_quotes_the_eighth_round_s_kl_overshoot_over_the_first_500k_steps():
    from curves import Runs

    steps = np.arange(2048, 1_000_001, 2048, dtype=float)
    first = int((steps <= 500_000).sum())  # 244 updates within 500k steps

    def runs(setting, env, kl, spike, late_spike):
        kls = []
        for _ in (0, 1):
            values = np.full_like(steps, kl)
            values[:5] = spike  # five updates per seed far above 5δ = 0.1, within the window
            values[-1] = late_spike  # past 500k: out of the window
            kls.append((steps, values))
        flat = [(steps, np.zeros_like(steps))] * 2
        return Runs(*setting, env, [0, 1], [1_000_000] * 2, flat, flat, [(np.array([]), np.array([]))] * 2, kls)

    settings = {}
    for env in rounds.ENVS:
        settings[(*rounds.EIGHTH_CHOICE, env)] = runs(rounds.EIGHTH_CHOICE, env, 0.01, 0.5, 9.0)
        settings[(*rounds.PPOSGD, env)] = runs(rounds.PPOSGD, env, 0.03, 0.07, 1.0)
    facts = rounds.ELEVENTH_ROUND.facts(settings)
    share = 10 / (2 * first)
    assert facts["overshoot_hopper"] == f"{share:.1%} above 5δ, the largest 0.50 (PPOSGD's largest 0.070)"
    assert facts["overshoot_reacher"] == facts["overshoot_halfcheetah"] == facts["overshoot_hopper"]
    del settings[(*rounds.PPOSGD, "Reacher-v5")]
    assert rounds.ELEVENTH_ROUND.facts(settings)["overshoot_reacher"] == "(no runs)"


def test_the_rule_between_stages_passes_over_a_candidate_that_cannot_be_a_default(tmp_path):
    """The winner with the largest mean is unfit (a learning test it fails): the next winner becomes the default, and
    the page says why the first cannot."""
    import dataclasses

    results = tmp_path / "runs"
    results.mkdir()
    pposgd, defaults = (-200, 4000, 1000), (-1000, 1000, 500)
    levels = {"broad": (-800, 1400, 700), "narrow": (-1100, 3000, 900)}  # broad ranks first by the mean
    _write_stage_levels(results, pposgd, defaults, levels)
    settings = ablation.load(results, 1_000_000)
    incumbent = dataclasses.replace(rounds.INCUMBENT_0_4, unfit=(("broad", "its seed 0 collapses on a learning test"),))
    stages = [
        (dataclasses.replace(rounds.FOURTH_STAGE, incumbent=incumbent), {"narrow"}),
        (dataclasses.replace(rounds.SIXTH_STAGE, incumbent=incumbent), {"broad"}),
    ]
    section = "\n".join(ablation.defaults_section(settings, stages, 1_000_000))
    rows = {line.split(" | ")[1]: line for line in section.splitlines() if line.startswith("| final")}
    assert rows["`broad`"].endswith("| wins, cannot be a default |") and rows["`narrow`"].endswith("| wins |")
    assert "`broad` cannot be a default: its seed 0 collapses on a learning test." in section
    assert "PPOKFAC's default is **`narrow`**." in section
    # nothing else fit to win: the defaults stay
    section = "\n".join(ablation.defaults_section(settings, stages[1:], 1_000_000))
    assert f"stays **`{rounds.DEFAULTS_0_4[1]}`**." in section


def test_the_twelfth_round_quotes_hopper_s_gap_at_1m_and_the_critic_s_median_explained_variance(tmp_path, monkeypatch):
    monkeypatch.setattr(rounds, "RESULTS", tmp_path)
    steps = np.arange(2048, 1_000_001 + 2048, 2048)
    for (algo, variant), level in ((rounds.DEFAULTS_0_7, 2000), (rounds.PPOSGD, 2500)):
        for seed in range(5):
            late = steps > 500_000
            explained = np.where(late, 0.90 + 0.01 * seed, 0.1)
            explained[np.argmax(late)] = -3.0  # one poor batch: the median does not see it
            rows = "".join(f"{t},{level + seed},{e}\n" for t, e in zip(steps, explained))
            path = tmp_path / f"{algo}__Hopper-v5__{variant}__1000k__s{seed}.csv"
            path.write_text("timesteps,mean_return,explained_variance\n" + rows)
    facts = rounds.TWELFTH_ROUND.facts({})
    # constant curves: the AUC and the return at 1M are the level, 2000 + the mean seed 2
    assert facts == {"hopper_auc": "2002 against PPOSGD's 2502", "hopper_end": "2002 against 2502", "hopper_ev": "0.90–0.94"}
    (tmp_path / "pposgd__Hopper-v5__default__1000k__s4.csv").unlink()
    assert set(rounds.TWELFTH_ROUND.facts({}).values()) == {"(no runs)"}


def test_the_twelfth_round_changes_only_gae_lambda_over_the_runs_of_its_baseline():
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    stage, screen = groups[rounds.NINTH_STAGE.group], groups[rounds.TWELFTH_ROUND.group]
    baseline = stage["variants"][rounds.TWELFTH_ROUND.baseline[1]]
    (change,) = screen["variants"].values()
    assert screen["base"] == stage["base"] and screen["algos"] == stage["algos"] == [rounds.TWELFTH_ROUND.baseline[0]]
    assert {key: value for key, value in change.items() if baseline.get(key) != value} == {"gae_lambda": 0.97}
    assert set(baseline) <= set(change)


def test_the_thirteenth_round_anneals_only_delta_over_the_twelfth_stage_s_choice_at_the_length_of_its_runs():
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    stage, screen = groups[rounds.TWELFTH_STAGE.group], groups[rounds.THIRTEENTH_ROUND.group]
    assert rounds.THIRTEENTH_ROUND.baseline == rounds.DEFAULTS_0_8 == ("ppokfac", next(iter(stage["variants"])))
    baseline = stage["variants"][rounds.DEFAULTS_0_8[1]]
    (change,) = screen["variants"].values()
    assert screen["base"] == stage["base"] and screen["algos"] == stage["algos"] == ["ppokfac"]
    assert set(screen["envs"]) == set(stage["envs"]) and set(screen["seeds"]) < set(stage["seeds"])
    # a schedule of the run's remaining progress: the round's runs are as long as the baseline's, which it reads
    assert screen["n_timesteps"] == stage["n_timesteps"] == rounds.THIRTEENTH_ROUND.budget == rounds.FINAL_BUDGET
    changed = {key: value for key, value in change.items() if baseline.get(key) != value}
    kfac_kwargs = {**baseline["kfac_kwargs"], "kl_clip": 0.01}  # the defaults' clip, written out
    assert changed == {"adaptive_lr_kwargs": {"delta": "lin_0.02"}, "kfac_kwargs": kfac_kwargs}
    assert set(baseline) <= set(change)


def test_the_thirteenth_round_quotes_the_late_gaps_of_0_8_0_s_defaults(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    for (algo, variant), level in ((rounds.DEFAULTS_0_8, 2000.0), (rounds.PPOSGD, 2500.0)):
        for env, scale in (("Hopper-v5", 1.0), ("Reacher-v5", -0.002)):
            for seed in range(5):
                write_run(results, algo, variant, env, seed, 1_000_000, scale * (level + seed))
    settings = ablation.load(results, 1_000_000)
    facts = rounds.THIRTEENTH_ROUND.facts(settings)
    assert facts == {
        # write_run's curves rise linearly to their level at 1M
        "hopper": "R@500k 1001 against 1251; R@1M 2002 against 2502",
        "reacher": "R@500k -2.0 against -2.5; R@1M -4.0 against -5.0",
    }
    del settings[(*rounds.PPOSGD, "Reacher-v5")]
    assert set(rounds.THIRTEENTH_ROUND.facts(settings).values()) == {"(no runs)"}


def test_acktr_s_code_settings_rule_comes_after_the_adam_critic_rule_and_keeps_its_choice_where_behind(tmp_path):
    results = tmp_path / "runs"
    results.mkdir()
    step, adam, code = rounds.ACKTR_LOG_STD_STEP, rounds.ACKTR_ADAM_CRITIC, rounds.ACKTR_CODE
    # the exact block stays, Adam's critic wins over it, the code's settings are above the exact block but behind Adam's
    levels = {step.incumbent: 1000, step.challenger: 900, adam.challenger: 1100, code.challenger: 1050}
    for variant, level in levels.items():
        for env in rounds.PUBLISHED_ACKTR:
            for seed in range(3):
                write_run(results, "acktr", variant, env, seed, 1_000_000, level + seed)
    settings = ablation.load(results, 1_000_000)
    text = "\n".join(tables.acktr_rule(settings, 1_000_000, code))
    assert text.startswith(f"Between ACKTR's setting by the rule above (`{adam.challenger}`) and the ACKTR code's settings")
    assert "the ACKTR code's setting is ahead on\n0 of 3 (none)" in text
    assert tables.acktr_choice(settings, 1_000_000, code) == adam.challenger
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    assert set(groups["screen_acktr_code"]["variants"]) == {code.challenger}
    assert groups["screen_acktr_code"]["eval_freq"] == groups["final_acktr_evaluated"]["eval_freq"]


# a stage's group is written once its round sends a variant on to it
_SWEPT_STAGES = [s for s in rounds.STAGES if s.group in yaml.safe_load(rounds.SWEEP.read_text())["groups"]]


@pytest.mark.parametrize("stage", _SWEPT_STAGES, ids=lambda s: s.group)
def test_a_stage_runs_its_round_s_variant_as_screened_at_1m_steps_and_5_seeds(stage):
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    final, screen = groups[stage.group], groups[stage.after.group]
    assert int(final["n_timesteps"]) == rounds.FINAL_BUDGET and final["seeds"] == list(range(rounds.FINAL_SEEDS))
    assert sorted(final["envs"]) == sorted(rounds.ENVS) and final["base"] == screen["base"]
    for variant, settings in final["variants"].items():
        assert screen["variants"][variant] == settings


def test_acktr_s_evaluated_group_runs_the_setting_acktr_s_rules_took_as_it_was_screened():
    # the committed runs decided the chain (docs/ablation.md): the code's settings led on one environment of three
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    evaluated, screen = groups["final_acktr_evaluated"], groups["screen_acktr_adam_critic"]
    assert evaluated["variants"] == screen["variants"] and set(evaluated["variants"]) == {rounds.ACKTR_ADAM_CRITIC.challenger}
    assert evaluated["base"] == screen["base"] and sorted(evaluated["envs"]) == sorted(screen["envs"])
    assert int(evaluated["n_timesteps"]) == int(screen["n_timesteps"]) and not set(evaluated["seeds"]) & set(screen["seeds"])


def test_acktr_s_dampening_rule_sets_only_the_code_s_momentum_convention_against_the_code_rule_s_choice():
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    rule = rounds.ACKTR_DAMPENING
    assert rule.incumbent is rounds.ACKTR_CODE and rounds.ACKTR_RULES[-1] is rule
    (defaults,) = groups["screen_acktr_adam_critic"]["variants"].values()
    screen = groups["screen_acktr_dampening"]
    (change,) = screen["variants"].values()
    assert set(screen["variants"]) == {rule.challenger}
    assert {k: v for k, v in change.items() if k != "kfac_kwargs"} == {k: v for k, v in defaults.items() if k != "kfac_kwargs"}
    assert change["kfac_kwargs"] == {**defaults["kfac_kwargs"], "dampening": 0.9}
    for key in ("algos", "envs", "seeds"):
        assert sorted(screen[key]) == sorted(groups["screen_acktr_adam_critic"][key])
    assert screen["n_timesteps"] == groups["screen_acktr_adam_critic"]["n_timesteps"] == rounds.FINAL_BUDGET


def test_acktr_s_first_updates_are_read_from_the_runs_kl_trust_scale_and_std(tmp_path):
    for env in rounds.PUBLISHED_ACKTR:
        for seed in range(3):
            name = f"acktr__{env}__v__1000k__s{seed}.csv"
            with open(tmp_path / name, "w", newline="") as file:
                writer = csv.DictWriter(file, ["timesteps", "kl", "trust_scale", "policy_std"])
                writer.writeheader()
                # an update that took no step (its cells empty, as sweep.py writes it) is not one of the ten
                writer.writerow(dict(timesteps=0, kl="", trust_scale="", policy_std=""))
                for update in range(12):
                    # the largest KL of the first ten updates is update 9's; update 11's, larger, is past them
                    kl = 100.0 if update == 11 else (seed + 1) * (update + 1) / 10
                    writer.writerow(
                        dict(timesteps=2048 * (update + 1), kl=kl, trust_scale=1 - update / 100, policy_std=0.5 + seed / 10)
                    )
    assert rounds.acktr_first_updates("v", tmp_path) == (
        "Hopper 1.00–3.00, the smallest ν 0.91; Reacher 1.00–3.00, the smallest ν 0.91; "
        "InvertedDoublePendulum 1.00–3.00, the smallest ν 0.91, the std then 0.50–0.70"
    )
    (tmp_path / "acktr__Reacher-v5__v__1000k__s2.csv").unlink()
    assert rounds.acktr_first_updates("v", tmp_path) == "(no runs)"


def test_the_thirteenth_round_s_stage_adds_seeds_3_and_4_to_the_round_s_own_runs():
    groups = yaml.safe_load(rounds.SWEEP.read_text())["groups"]
    stage, screen = groups[rounds.THIRTEENTH_STAGE.group], groups[rounds.THIRTEENTH_ROUND.group]
    assert rounds.THIRTEENTH_STAGE.after is rounds.THIRTEENTH_ROUND
    assert rounds.THIRTEENTH_STAGE.incumbent.setting == rounds.DEFAULTS_0_8
    # the same variant, settings and length: seeds 0-2 of the stage are the round's runs, by name
    assert stage["variants"] == screen["variants"] and stage["base"] == screen["base"]
    assert stage["n_timesteps"] == screen["n_timesteps"] == rounds.FINAL_BUDGET
    assert sorted(stage["envs"]) == sorted(screen["envs"]) and stage["seeds"] == list(range(rounds.FINAL_SEEDS))
