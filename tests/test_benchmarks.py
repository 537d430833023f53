"""The sweep harness (benchmarks/sweep.py) and the report (benchmarks/report.py) that turn runs into docs/results.md."""

from __future__ import annotations

import copy
import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from scipy import stats as scipy_stats

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _module(name: str):
    # the scripts import their sibling modules (curves, judging) as `python benchmarks/x.py` lets them
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


sweep = _module("sweep")
report = _module("report")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path) as file:
        return list(csv.DictReader(file))


def test_a_sweep_writes_curves_and_resumes(tmp_path):
    spec = tmp_path / "tiny.yml"
    spec.write_text(
        "groups:\n"
        "  g:\n"
        "    algos: [ppokfac, pposgd]\n"
        "    envs: [Pendulum-v1]\n"
        "    seeds: [0]\n"
        "    n_timesteps: 4096\n"
        "    variants:\n"
        "      default: {}\n"
        "      small: {n_steps: 256}\n"
    )
    results = tmp_path / "runs"
    command = [sys.executable, str(BENCHMARKS / "sweep.py"), str(spec), "--results", str(results), "--jobs", "2"]
    first = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    assert "4 runs, 0 finished before, 4 to do, 2 at a time" in first
    names = sorted(p.stem for p in results.glob("*.json"))
    assert names == [f"{a}__Pendulum-v1__{v}__4k__s0" for a in ("ppokfac", "pposgd") for v in ("default", "small")]

    # the entry's 4 environments x 512 steps per iteration; the variant's 4 x 256
    for algo in ("ppokfac", "pposgd"):
        default = _rows(results / f"{algo}__Pendulum-v1__default__4k__s0.csv")
        assert [int(r["timesteps"]) for r in default] == [2048, 4096]
        assert [int(r["iterations"]) for r in default] == [1, 2]
        small = _rows(results / f"{algo}__Pendulum-v1__small__4k__s0.csv")
        assert [int(r["timesteps"]) for r in small] == [1024, 2048, 3072, 4096]
        for rows in (default, small):
            train, wall = [float(r["train_time"]) for r in rows], [float(r["wall_time"]) for r in rows]
            assert all(np.isfinite(float(r["mean_return"])) for r in rows)
            assert 0 < train[0] < train[-1] < wall[-1]  # cumulative, train() a part of the whole
            assert int(rows[-1]["episodes"]) == 4096 // 200  # Pendulum's episodes last 200 steps
            # every update with a learning rate moved the policy: PPOSGD's KL is measured by the harness, K-FAC's by
            # the algorithm; PPOSGD's linear schedule is 0 at the last update of a run of 4 environments, whose KL is
            # then exactly 0 (measured on the rows as they were before train() reordered them)
            moved = [r for r in rows if float(r["learning_rate"]) > 0]
            assert all(0 < float(r["kl"]) < 1 for r in moved)
            assert len(moved) == len(rows) - (algo == "pposgd")
            assert all(float(r["kl"]) == 0 and float(r["kl_std"]) == 0 for r in rows if r not in moved)
            scales = [r["trust_scale"] for r in rows]
            assert all(0 < float(x) <= 1 for x in scales) if algo == "ppokfac" else scales == [""] * len(rows)
            # the Gaussian policy's std starts at exp(0) = 1 and the updates move it
            assert all(0 < float(r["policy_std"]) < 10 and float(r["policy_std"]) != 1.0 for r in rows)
            # the std's part of the KL: of the same update, no more than its whole
            assert all(0 < float(r["kl_std"]) <= float(r["kl"]) * (1 + 1e-4) for r in moved)
            # the critic's explained variance on each batch, before its update and after: at most 1, and finite (the
            # returns of a batch vary)
            for column in ("explained_variance", "fitted_explained_variance"):
                assert all(np.isfinite(float(r[column])) and float(r[column]) <= 1 for r in rows)
        summary = json.loads((results / f"{algo}__Pendulum-v1__small__4k__s0.json").read_text())
        assert summary["hyperparams"]["n_steps"] == "256" and summary["overrides"] == {"n_steps": 256}
        assert summary["final_return"] == pytest.approx(float(small[-1]["mean_return"]), abs=1e-3)
    gradient_steps = [int(r["gradient_steps"]) for r in _rows(results / "pposgd__Pendulum-v1__default__4k__s0.csv")]
    assert gradient_steps == [10, 20]  # 10 epochs per iteration (SB3's n_updates)

    before = {p: p.stat().st_mtime_ns for p in results.iterdir()}
    again = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    assert "4 runs, 4 finished before, 0 to do" in again
    assert {p: p.stat().st_mtime_ns for p in results.iterdir()} == before
    assert not list(results.glob("*.lock"))

    # a resumed sweep counts its progress against what it has to do, not against every run
    (results / "pposgd__Pendulum-v1__small__4k__s0.json").unlink()
    resumed = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    assert "4 runs, 3 finished before, 1 to do" in resumed
    assert "[1/1] finished pposgd__Pendulum-v1__small__4k__s0" in resumed


def test_the_std_s_part_of_the_kl_is_the_kl_between_gaussians_of_the_old_mean():
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from torch.distributions import Normal, kl_divergence

    torch.manual_seed(0)
    mean_old, mean_new = torch.randn(50, 3), torch.randn(50, 3)
    log_std_old, log_std_new = torch.randn(3) * 0.3, torch.randn(3) * 0.3
    old = DiagGaussianDistribution(3).proba_distribution(mean_old, log_std_old)
    new = DiagGaussianDistribution(3).proba_distribution(mean_new, log_std_new)
    expected = kl_divergence(Normal(mean_old, log_std_old.exp()), Normal(mean_old, log_std_new.exp())).sum(-1).mean()
    assert sweep.std_kl(old, new) == pytest.approx(expected.item(), rel=1e-5)
    # the rest of the whole KL is the mean's part, Σ Δμ² / 2σ_new²
    whole = kl_divergence(old.distribution, new.distribution).sum(-1).mean().item()
    mean_part = ((mean_new - mean_old) ** 2 / (2 * log_std_new.exp() ** 2)).sum(-1).mean().item()
    assert whole - sweep.std_kl(old, new) == pytest.approx(mean_part, rel=1e-5)
    assert sweep.std_kl(old, old) == pytest.approx(0.0, abs=1e-7)
    categorical = DiagGaussianDistribution(3).proba_distribution(mean_old, log_std_old)
    categorical.distribution = torch.distributions.Categorical(logits=mean_old)
    assert sweep.std_kl(categorical, categorical) is None


def test_a_sweep_s_evaluations_leave_the_training_as_it_was(tmp_path):
    group = "    algos: [ppokfac]\n    envs: [Pendulum-v1]\n    seeds: [0]\n    n_timesteps: 6144\n"
    spec = tmp_path / "eval.yml"
    spec.write_text(f"groups:\n  plain:\n{group}  evaluated:\n{group}    eval_freq: 4000\n    eval_episodes: 3\n")
    curves = {}
    for name in ("plain", "evaluated"):
        results = tmp_path / name
        command = [sys.executable, str(BENCHMARKS / "sweep.py"), str(spec), "--results", str(results), "--groups", name]
        subprocess.run(command, capture_output=True, text=True, check=True)
        curves[name] = _rows(results / "ppokfac__Pendulum-v1__default__6k__s0.csv")
    timing = ("wall_time", "train_time")
    assert [{k: v for k, v in r.items() if k not in timing} for r in curves["evaluated"]] == [
        {k: v for k, v in r.items() if k not in timing} for r in curves["plain"]
    ]
    assert not (tmp_path / "plain" / "ppokfac__Pendulum-v1__default__6k__s0.eval.csv").exists()
    # due at 4000: at the end of the first iteration past it (2048 steps each); the next, 8000, is past the run
    evaluations = _rows(tmp_path / "evaluated" / "ppokfac__Pendulum-v1__default__6k__s0.eval.csv")
    assert [int(r["due"]) for r in evaluations] == [4000] and [int(r["timesteps"]) for r in evaluations] == [4096]
    assert [int(r["episodes"]) for r in evaluations] == [3]
    # Pendulum's return per 200-step episode lies in [-16.27 * 200, 0]
    assert all(-3300 < float(r["mean_return"]) <= 0 and float(r["std_return"]) >= 0 for r in evaluations)
    summary = json.loads((tmp_path / "evaluated" / "ppokfac__Pendulum-v1__default__6k__s0.json").read_text())
    assert summary["final_eval_return"] == pytest.approx(float(evaluations[-1]["mean_return"]), abs=1e-3)
    assert summary["eval_freq"] == 4000 and summary["eval_episodes"] == 3
    # a run finished without evaluations is not run again where a group asks for them: its curve is committed
    command = [sys.executable, str(BENCHMARKS / "sweep.py"), str(spec), "--results", str(tmp_path / "plain")]
    listed = subprocess.run(command + ["--list"], capture_output=True, text=True, check=True).stdout.splitlines()
    assert [line.split()[0] for line in listed] == ["done"]  # one run, named by both groups


def test_a_sweep_group_s_evaluation_settings_are_checked(tmp_path):
    spec = tmp_path / "bad.yml"
    for key, value in (("eval_freq", -1), ("eval_episodes", 0), ("eval_freq", "often")):
        spec.write_text(
            f"groups:\n  g:\n    algos: [ppokfac]\n    envs: [Pendulum-v1]\n    seeds: [0]\n    n_timesteps: 4096\n"
            f"    {key}: {value}\n"
        )
        with pytest.raises(SystemExit, match=f"invalid {key}="):
            sweep.load_sweep(spec, None)


def test_a_run_held_by_a_live_sweep_is_left_to_it(tmp_path):
    run = sweep.Run("ppokfac", "Pendulum-v1", 0, 4096)
    tmp_path.joinpath(f"{run.name}.lock").write_text(str(subprocess.os.getpid()))  # this process: alive
    assert not sweep._take(run, tmp_path)
    tmp_path.joinpath(f"{run.name}.lock").write_text("999999999")  # no such process: a dead sweep's lock
    assert sweep._take(run, tmp_path)


def _setting(finals, algo="ppokfac", variant="default", env="Hopper-v5", n_steps=2048):
    """Seeds whose return grows linearly with the timesteps to its final value, one iteration per n_steps."""
    curves = []
    for final in finals:
        t = np.arange(n_steps, 1_000_001, float(n_steps))
        curves.append(report.Curve(t, np.arange(1, len(t) + 1.0), final * t / t[-1], 0.01 * t, 0.1 * t))
    return report.Setting(algo, variant, env, 1_000_000, list(finals), curves, [])


def _summaries(n: int, **fields) -> list[dict]:
    """n runs' summaries with what the report reads of them (fields override the defaults)."""
    summary = {"machine": "host x86_64, 2 cores", "versions": {}, "train_time": 1.0, "iterations": 488, "wall_time": 600.0}
    return [summary | fields for _ in range(n)]


def test_the_verdict_rule():
    assert report.compare(_setting([1000, 1010, 990]), _setting([500, 510, 490])) == "better"
    assert report.compare(_setting([500, 510, 490]), _setting([1000, 1010, 990])) == "worse"
    assert report.compare(_setting([500, 1500, 1000]), _setting([900, 1100, 1000])) == "tie"
    # fewer than 3 seeds: no verdict either way
    assert report.compare(_setting([1000, 1010]), _setting([500, 510, 490])) == "unmeasured"
    assert report.compare(None, _setting([500, 510, 490])) == "unmeasured"
    assert report.difference_ci([3.0, 3.0, 3.0], [1.0, 1.0, 1.0]) == (2.0, 2.0, 2.0)


def test_the_verdict_interval_is_welch_s_t_interval():
    """Against the textbook formula: Welch–Satterthwaite degrees of freedom and the t quantile from scipy."""
    a, b = np.array([3157.0, 1179.0, 1257.0]), np.array([1170.0, 1115.0, 1203.0])
    va, vb = a.var(ddof=1) / 3, b.var(ddof=1) / 3
    df = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 2)
    half = scipy_stats.t.ppf(0.975, df) * np.sqrt(va + vb)
    difference, low, high = report.difference_ci(list(a), list(b))
    assert difference == pytest.approx(a.mean() - b.mean())
    assert (low, high) == pytest.approx((difference - half, difference + half))
    # HalfCheetah's 8 against 4 epochs: one seed (3157) standing apart makes no difference here, where a
    # percentile bootstrap's interval excluded 0
    assert low < 0 < high
    assert report.compare(_setting(list(a)), _setting(list(b))) == "tie"
    # the table's interval of a mean: Student t with n − 1 degrees of freedom
    values = np.array([1392.0, 2050.0, 2201.0])
    half = scipy_stats.t.ppf(0.975, 2) * values.std(ddof=1) / np.sqrt(3)
    assert report.mean_ci(values) == pytest.approx((values.mean() - half, values.mean() + half))


def test_the_band_is_the_mean_over_seeds_and_lies_within_the_seeds():
    setting = _setting([100.0, 200.0, 600.0])
    end = setting.curves[0].timesteps[-1]
    grid, mean, low, high = report.band(setting, "timesteps", np.linspace(0, end + 5000, 11), np.random.default_rng(0))
    assert grid[-1] <= end  # cut to where every seed has data
    _, mean, low, high = report.band(setting, "timesteps", np.linspace(0, end, 11), np.random.default_rng(0))
    assert mean[-1] == pytest.approx(300.0)
    assert 100.0 <= low[-1] <= mean[-1] <= high[-1] <= 600.0


def test_the_page_states_each_verdict(tmp_path):
    """Runs built so that PPOKFAC beats PPOSGD everywhere: the page must say which of the report's claims agree."""
    settings = {}
    for env in ("HalfCheetah-v5", "Hopper-v5", "Reacher-v5", "InvertedDoublePendulum-v5", "Swimmer-v5"):
        for algo, level in (("ppokfac", 1000), ("pposgd", 500)):
            s = _setting([level - 10, level, level + 10], algo=algo, env=env)
            s.summaries = _summaries(3, train_time=1.0 if algo == "ppokfac" else 20.0)
            settings[algo, "default", env] = s
    out = tmp_path / "results.md"
    report.write_report(settings, out)
    page = out.read_text()
    assert "| Hopper-v5 | PPOKFAC > PPOSGD | PPOKFAC > PPOSGD | yes |" in page
    assert "| InvertedDoublePendulum-v5 | PPOKFAC ≈ PPOSGD (tie) | PPOKFAC > PPOSGD | no |" in page
    assert "| Swimmer-v5 | PPOKFAC < PPOSGD | PPOKFAC > PPOSGD | no |" in page
    assert (
        "**Verdict: partly reproduced.** The comparison agrees with the report on 3 of 5 environments; another difference "
        "than the report's on InvertedDoublePendulum-v5 (PPOKFAC > PPOSGD), Swimmer-v5 (PPOKFAC > PPOSGD)."
    ) in page
    assert "**Verdict: reproduced.** PPOKFAC's time in train() is 0.050 of PPOSGD's on 5 of 5 environments (" in page
    # no epochs or batch-size runs: never a verdict on them
    assert page.count("**Verdict: not measured yet.**") == 3
    assert (tmp_path / "results" / "sample_complexity.png").is_file()
    # the algorithm pages include question 1's final returns; there was no ACKTR run
    table = (tmp_path / "results" / "final_returns.md").read_text()
    assert "| Hopper-v5 | 1000.0 (3 seeds) | 500.0 (3 seeds) | — |" in table
    # Hopper tied: a tie is told apart from a contrary result
    tied = _setting([400, 1000, 1600], "pposgd")
    tied.summaries = settings["pposgd", "default", "Hopper-v5"].summaries
    settings["pposgd", "default", "Hopper-v5"] = tied
    page = _page(tmp_path, settings)
    assert (
        "The comparison agrees with the report on 2 of 5 environments; a tie where the report has a winner on Hopper-v5 "
        "(no evidence either way); another difference than the report's on InvertedDoublePendulum-v5"
    ) in page


def test_the_step_size_table_reads_the_second_half_of_each_run(tmp_path):
    """KL at 2δ in the second half of every PPOKFAC run, the clip binding on every other iteration; PPOSGD at 5δ."""
    delta = report.DELTA
    settings = {}
    for algo, late_kl in (("ppokfac", 2 * delta), ("pposgd", 5 * delta)):
        s = _setting([1000, 1010, 990], algo=algo)
        for c in s.curves:
            n = len(c.timesteps)
            c.kl = np.where(np.arange(n) < n // 2, 100 * delta, late_kl)  # the first half must not count
            c.learning_rate = np.full(n, 0.01)
            c.trust_scale = np.tile([1.0, 0.5], n)[:n] if algo == "ppokfac" else np.full(n, np.nan)
        s.summaries = _summaries(3)
        settings[algo, "default", "Hopper-v5"] = s
    row = report.step_size_row(settings["ppokfac", "default", "Hopper-v5"])
    assert row["kl"] == pytest.approx(2 * delta) and row["above"] == 1.0 and row["below"] == 0.0
    assert row["clipped"] == pytest.approx(0.5, abs=0.01) and row["seeds"] == 3
    assert np.isnan(report.step_size_row(settings["pposgd", "default", "Hopper-v5"])["clipped"])
    assert (
        report.step_size_row(report.Setting("acktr", "default", "Hopper-v5", 1, [1.0], [report.Curve(*[np.ones(3)] * 5)], []))
        is None
    )

    # a wider trust region at the same KL: read against its own δ, at its radius
    wide = _setting([1000, 1010, 990], variant="delta_0.01")
    for c, kl in zip(wide.curves, (0.01, 0.0105, 0.0095)):
        c.kl, c.learning_rate, c.trust_scale = np.full(len(c.timesteps), kl), np.full(len(c.timesteps), 0.01), None
    wide.summaries = _summaries(3, hyperparams={"adaptive_lr_kwargs": "{'delta': 0.01}"})
    assert report.run_delta(wide) == 0.01 and report.run_delta(settings["pposgd", "default", "Hopper-v5"]) == delta
    settings["ppokfac", "delta_0.01", "Hopper-v5"] = wide
    out = tmp_path / "results.md"
    report.write_report(settings, out)
    page = out.read_text()
    assert "| Hopper-v5 | PPOKFAC, δ 0.01 | 3 | 0.01 | 0.01 | 1.00 | 0% | 0% | — |" in page
    assert "The wider radius moves the policy 2.5 times as far per update (KL 0.004 → 0.01," in page
    assert "| Hopper-v5 | PPOKFAC | 3 | 0.01 | 0.004 | 2.00 | 100% | 0% | 50% |" in page
    assert "| Hopper-v5 | PPOSGD | 3 | 0.01 | 0.01 | 5.00 | 100% | 0% | — |" in page
    assert "One PPOSGD update moves the policy 2.5 times as far" in page and "(Hopper-v5 2.5)" in page
    # the summary sits before the sections and links to them
    summary = page.index("## Summary")
    assert summary < page.index("## 1. Sample complexity")
    assert "| [3. Epochs](#3-epochs) | **not measured yet** |" in page


def _page(tmp_path, settings) -> str:
    """The page written from these settings; those without summaries get the defaults of _summaries."""
    for s in settings.values():
        s.summaries = s.summaries or _summaries(s.n)
    out = tmp_path / "results.md"
    report.write_report(settings, out)
    return out.read_text()


def _verdict(page: str, section: str) -> str:
    body = page[page.index(f"## {section}") :]
    return body[body.index("**Verdict: ") :].split("\n", 1)[0]


def test_the_batch_size_verdict_compares_at_the_same_number_of_updates(tmp_path):
    """Equal returns per timestep: at 1M / 4096 updates the 1024 batches have seen a quarter of the samples."""
    settings = {}
    for env in ("Hopper-v5", "HalfCheetah-v5"):
        settings["ppokfac", "default", env] = _setting([990, 1000, 1010], env=env)
        for n in (1024, 4096):
            settings["ppokfac", f"n_steps_{n}", env] = _setting([990, 1000, 1010], "ppokfac", f"n_steps_{n}", env, n)
    page = _page(tmp_path, settings)
    assert "| Hopper-v5 | 4096 > 1024 | after 244 updates: batch 4096 1000.0, batch 1024 250.0 | 1024 ≈ 4096 (tie) |" in page
    assert "the larger batch is ahead at the same number of updates on 2 of 2 environments" in page
    verdict = _verdict(page, "2. Batch size")
    assert verdict.startswith("**Verdict: reproduced.** Per update, the larger batch is ahead in 2 of 2 comparisons.")


@pytest.mark.parametrize(
    "finals, verdict",
    [
        # more epochs never help and one epoch is never beaten: the report's claim
        ({1: [990, 1000, 1010], 2: [990, 1000, 1010], 4: [980, 990, 1000], 8: [490, 500, 510]}, "reproduced"),
        # 8 epochs beat 1 but tie the noisy 2 (and 2 ties 1): against 2 alone this would read "reproduced"
        ({1: [990, 1000, 1010], 2: [500, 1250, 2000], 4: [990, 1000, 1010], 8: [1490, 1500, 1510]}, "not reproduced"),
        # one epoch is never beaten, but 8 epochs beat 4
        ({1: [990, 1000, 1010], 2: [990, 1000, 1010], 4: [490, 500, 510], 8: [990, 1000, 1010]}, "partly reproduced"),
    ],
)
def test_the_epochs_verdict_compares_every_pair(tmp_path, finals, verdict):
    settings = {}
    for env in ("Hopper-v5", "HalfCheetah-v5"):
        settings["acktr", "default", env] = _setting(finals[1], "acktr", env=env)
        settings["ppokfac", "default", env] = _setting(finals[2], env=env)
        for e in (4, 8):
            settings["ppokfac", f"n_epochs_{e}", env] = _setting(finals[e], "ppokfac", f"n_epochs_{e}", env)
    page = _page(tmp_path, settings)
    assert _verdict(page, "3. Epochs").startswith(f"**Verdict: {verdict}.**")
    if verdict == "not reproduced":
        assert "| Hopper-v5 | 2 ≈ 1 (tie) | 4 ≈ 1 (tie) | 8 > 1 | 4 ≈ 2 (tie) | 8 ≈ 2 (tie) | 8 > 4 |" in page
        assert "More epochs beat fewer in 4 of 12 comparisons; no other number of epochs beats one epoch" in page


@pytest.mark.parametrize(
    "adapted, words, verdict",
    [
        ([45, 50, 55], "PPOSGD > PPOKFAC", "partly reproduced.** PPOSGD is ahead in 1 of 2 comparisons (1 tie; a tie"),
        # PPOSGD behind the adapted rate and tied with the linear one: ties are told apart from contrary results
        (
            [195, 200, 205],
            "PPOSGD < PPOKFAC",
            "not reproduced.** PPOSGD is ahead in 0 of 2 comparisons (1 tie, 1 the other way;",
        ),
    ],
)
def test_the_swimmer_verdict_needs_ppo_sgd_ahead_of_both_learning_rate_rules(tmp_path, adapted, words, verdict):
    settings = {
        ("pposgd", "default", "Swimmer-v5"): _setting([95, 100, 105], "pposgd", env="Swimmer-v5"),
        ("ppokfac", "default", "Swimmer-v5"): _setting(adapted, env="Swimmer-v5"),
        ("ppokfac", "linear_lr", "Swimmer-v5"): _setting([95, 100, 105], "ppokfac", "linear_lr", "Swimmer-v5"),
    }
    page = _page(tmp_path, settings)
    assert f"PPOSGD against PPOKFAC (adapted): {words}; against PPOKFAC (linear): PPOSGD ≈ PPOKFAC (tie)." in page
    assert _verdict(page, "5. Swimmer").startswith(f"**Verdict: {verdict}")


@pytest.mark.parametrize("eight, words", [(1500, "(8 > 2; PPOSGD 2000)"), (1000, "(8 ≈ 2 (tie); PPOSGD 2000)")])
def test_more_epochs_are_read_at_the_kl_per_update_the_rule_holds(tmp_path, eight, words):
    settings = {
        ("ppokfac", "default", "Hopper-v5"): _setting([990, 1000, 1010]),
        ("ppokfac", "n_epochs_8", "Hopper-v5"): _setting([eight - 10, eight, eight + 10], "ppokfac", "n_epochs_8"),
        ("pposgd", "default", "Hopper-v5"): _setting([1990, 2000, 2010], "pposgd"),
    }
    for (_, variant, _), s in settings.items():
        for c in s.curves:
            n = len(c.timesteps)
            c.kl, c.trust_scale = np.full(n, report.DELTA), np.ones(n)
            c.learning_rate = np.full(n, 0.001 if variant == "n_epochs_8" else 0.004)
    page = _page(tmp_path, settings)
    bullet = page[page.index("- **More, smaller K-FAC steps.**") :].split("- **Seeds.**")[0]
    assert "Hopper-v5: η 0.004 → 0.001, KL per update 1.00 δ → 1.00 δ, final return 1000 → " in bullet
    assert words in bullet
    assert ("is not the whole difference" in bullet) == (eight > 1000)
    assert ("are not clearly better here" in bullet) == (eight == 1000)


def test_the_humanoid_section_says_what_was_run_and_what_the_report_s_length_would_take(tmp_path):
    settings = {
        ("ppokfac", "default", "Humanoid-v5"): _setting([600], env="Humanoid-v5"),
        ("pposgd", "default", "Humanoid-v5"): _setting([700], "pposgd", env="Humanoid-v5"),
    }
    for (algo, _, _), s in settings.items():
        s.n_timesteps = 2_000_000
        s.curves[0].timesteps = 2 * s.curves[0].timesteps
        rate = "lin_1e-4" if algo == "pposgd" else "0.03"
        s.summaries = _summaries(
            1,
            iterations=976,
            wall_time=3600.0 if algo == "ppokfac" else 6000.0,
            timesteps=2_000_000,
            hyperparams={"learning_rate": rate},
        )
    # PPOSGD rises to 700 in the first half and stays there; PPOKFAC's straight line to 600 never catches up
    sgd = settings["pposgd", "default", "Humanoid-v5"].curves[0]
    sgd.mean_return = np.minimum(sgd.mean_return * 2, 700.0)
    page = _page(tmp_path, settings)
    assert "On these curves PPOSGD leads all along (1 seed: no verdict)." in page
    # the same, with PPOKFAC rising to 1200: it passes PPOSGD's 700 at 2M · 700 / 1200 = 1.17M steps
    kfac = settings["ppokfac", "default", "Humanoid-v5"].curves[0]
    kfac.mean_return = 2 * kfac.mean_return
    assert "On these curves PPOKFAC leads from 1.17M steps to the end" in _page(tmp_path, settings)
    kfac.mean_return = kfac.mean_return / 2
    # PPOSGD's linear schedule over 2M steps: mean 1e-4 / 2; the same steps of a 10M schedule: 1e-4 · (1 - 0.1)
    assert "its mean over the run is 5e-05, against 9e-05 over the same steps of the report's 10M schedule." in page
    assert "PPOKFAC's learning rate decays" not in page
    assert "What was run here, the sweep's `humanoid` group: PPOKFAC 2M steps, 1 seed; PPOSGD 2M steps, 1 seed." in (
        " ".join(page.split())
    )
    # 10M steps: 5 h and 8.3 h per seed; 3 seeds of each: 40 h of runs, 20 h two at a time
    assert "10M steps take 5.0 h (PPOKFAC) and 8.3 h (PPOSGD) per seed" in page
    assert "about 40 h of runs, 20 h" in page
    assert "Final returns at 2M: PPOKFAC 600, PPOSGD 700 (in the report PPOKFAC is still behind at this point)." in page
    assert _verdict(page, "Humanoid") == (
        "**Verdict: not measurable here.** 2M steps, 1 seed each: PPOSGD leads all along (PPOKFAC 600, PPOSGD 700 at the "
        "end), where the report has PPOKFAC behind until about 4M; fewer than 3 seeds give no verdict. 10M steps with 3 "
        "seeds: about 20 h of this machine."
    )


def test_a_sweep_group_s_base_settings_apply_to_their_algorithm_under_each_variant(tmp_path):
    sweep_file = tmp_path / "sweep.yml"
    sweep_file.write_text(
        "groups:\n  g:\n    algos: [ppokfac, pposgd]\n    envs: [Hopper-v5]\n    seeds: [0]\n    n_timesteps: 1000\n"
        "    base: {ppokfac: {critic_fit: joint, gae_lambda: 0.9, kfac_kwargs: {free_curvature: exact}}}\n"
        "    variants:\n      plain: {}\n      lam: {gae_lambda: 0.97, kfac_kwargs: {damping: 0.03}}\n"
    )
    runs = {(r.algo, r.variant): r for r in sweep.load_sweep(sweep_file, None)}
    assert runs[("ppokfac", "plain")].overrides == {
        "critic_fit": "joint",
        "gae_lambda": 0.9,
        "kfac_kwargs": {"free_curvature": "exact"},
    }
    # the variant's keys win, and go into the base's kfac_kwargs
    lam = {"critic_fit": "joint", "gae_lambda": 0.97, "kfac_kwargs": {"free_curvature": "exact", "damping": 0.03}}
    assert runs[("ppokfac", "lam")].overrides == lam
    assert runs[("pposgd", "lam")].overrides == {"gae_lambda": 0.97, "kfac_kwargs": {"damping": 0.03}}
    assert runs[("ppokfac", "plain")].name == "ppokfac__Hopper-v5__plain__1k__s0"  # the base is not in the name
    for base, match in [("{acktr: {critic_fit: joint}}", "base names \\['acktr'\\]"), ("{critic_fit: joint}", "invalid base")]:
        sweep_file.write_text(
            f"groups:\n  g:\n    algos: [ppokfac]\n    envs: [Hopper-v5]\n    seeds: [0]\n    base: {base}\n"
        )
        with pytest.raises(SystemExit, match=match):
            sweep.load_sweep(sweep_file, None)


def test_the_report_s_sweep_runs_ppokfac_and_acktr_with_the_report_s_settings():
    from sb3_kfac import report_settings

    runs = [r for r in sweep.load_sweep(BENCHMARKS / "sweeps" / "report.yml", None) if r.algo in ("ppokfac", "acktr")]
    assert runs and all(r.overrides == report_settings() for r in runs if r.variant == "default")
    delta = [r for r in runs if r.variant == "delta_0.01"]
    assert delta and all(r.overrides == {**report_settings(), "adaptive_lr_kwargs": {"delta": 0.01}} for r in delta)


def test_the_ablation_s_base_is_report_settings_so_its_variants_mean_what_they_meant():
    from sb3_kfac import report_settings

    # a variant names every setting that it changes over this base; anything else comes from the packaged entry,
    # whose defaults the ablation moves (GAE's λ among them since 0.8.0)
    for name in ("ablation.yml", "report.yml"):
        assert yaml.safe_load((BENCHMARKS / "sweeps" / name).read_text())["report"] == report_settings(), name


def test_the_distributed_benchmark_counts_every_rank_s_steps(torchrun_lock):
    command = [sys.executable, str(BENCHMARKS / "bench_distributed.py"), "--timesteps", "2048", "--algos", "ppokfac"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    rows = [line.split("|")[1:-1] for line in done.stdout.splitlines() if line.startswith("| ppokfac")]
    assert [int(r[1]) for r in rows] == [1, 2]
    assert float(rows[0][3]) == 1.0 and all(float(r[2]) > 0 and float(r[4]) > 0 for r in rows)


def test_a_data_parallel_sweep_run_writes_one_curve_of_every_rank_s_steps(tmp_path, torchrun_lock):
    spec = tmp_path / "w2.yml"
    spec.write_text(
        "groups:\n  g:\n    algos: [ppokfac]\n    envs: [Pendulum-v1]\n    seeds: [0]\n    n_timesteps: 8192\n"
        "    world_size: 2\n    variants:\n      small: {n_steps: 256}\n"
    )
    (run,) = sweep.load_sweep(spec, None)
    assert run.name == "ppokfac__Pendulum-v1__small__8k__s0__w2" and run.world_size == 2
    results = tmp_path / "runs"
    command = [sys.executable, str(BENCHMARKS / "sweep.py"), str(spec), "--results", str(results), "--jobs", "2"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "[1/1] finished" in done.stdout, done.stdout + (results / f"{run.name}.log").read_text()
    # each rank: 4 environments x 256 steps per update, so an update takes 2048 steps of the run's 8192
    rows = _rows(results / f"{run.name}.csv")
    assert [int(r["timesteps"]) for r in rows] == [2048, 4096, 6144, 8192]
    assert int(rows[-1]["episodes"]) == 4096 // 200  # rank 0's episodes: its half of the steps
    summary = json.loads((results / f"{run.name}.json").read_text())
    assert summary["timesteps"] == 8192 and summary["world_size"] == 2 and summary["iterations"] == 4
    assert sorted(p.name for p in results.iterdir()) == [f"{run.name}{s}" for s in (".csv", ".json", ".log")]
    spec.write_text(spec.read_text().replace("world_size: 2", "world_size: 0"))
    with pytest.raises(SystemExit, match="invalid world_size=0"):
        sweep.load_sweep(spec, None)


def test_the_sweep_never_runs_more_processes_than_its_jobs(tmp_path, monkeypatch):
    """Runs of world size 1 and 2 under --jobs 2: two 1-process runs at once, a 2-rank run only when both slots
    are free; under --jobs 1 one run at a time, a 2-rank run alone. A run finished before is skipped."""
    running: list[sweep.Run] = []
    peaks: list[int] = []  # the processes running, each time one starts

    class FakeProcess:
        def __init__(self, command, stdout, stderr, env):
            self.run = sweep.Run(**json.loads(command[command.index("--run-one") + 1]))
            self.polls, self.returncode, self.pid = 0, None, 999999999
            running.append(self.run)
            peaks.append(sum(r.world_size for r in running))

        def poll(self):  # running at the first look, finished at the second
            self.polls += 1
            if self.polls < 2:
                return None
            running.remove(self.run)
            self.run.path(results, ".json").write_text(json.dumps({"final_return": 0.0}))
            self.returncode = 0
            return 0

    monkeypatch.setattr(sweep.subprocess, "Popen", FakeProcess)
    monkeypatch.setattr(sweep.time, "sleep", lambda seconds: None)
    results = tmp_path / "runs"
    results.mkdir()
    worlds = [1, 1, 2, 1, 1, 2]
    runs = [sweep.Run("ppokfac", "Hopper-v5", seed, 1000, world_size=w) for seed, w in enumerate(worlds)]
    for jobs, expected in ((2, [1, 2, 2, 1, 2]), (1, [1, 1, 2, 1, 2])):
        for run in runs:
            run.path(results, ".json").unlink(missing_ok=True)
        runs[3].path(results, ".json").write_text("{}")  # finished before
        peaks.clear()
        assert sweep.sweep(runs, results, jobs=jobs, status_every=1e9) == 0
        assert peaks == expected
    # past --start-until nothing starts, and the runs are left as they were
    for run in runs:
        run.path(results, ".json").unlink(missing_ok=True)
    peaks.clear()
    assert sweep.sweep(runs, results, jobs=2, status_every=1e9, start_until=sweep.time.time() - 1) == 0
    assert peaks == [] and not list(results.glob("*.json")) and not list(results.glob("*.lock"))


def test_a_start_until_that_is_not_a_time_is_refused_by_name():
    command = [sys.executable, str(BENCHMARKS / "sweep.py"), str(BENCHMARKS / "sweeps" / "report.yml"), "--start-until", "5pm"]
    refused = subprocess.run(command, capture_output=True, text=True)
    assert refused.returncode == 2 and "--start-until must be a local time in ISO 8601" in refused.stderr


def test_the_end_to_end_benchmark_counts_each_optimizer_s_state():
    command = [sys.executable, str(BENCHMARKS / "bench_end_to_end.py"), "--env", "Pendulum-v1", "--timesteps", "4096"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in done.stdout.splitlines() if line.startswith("| PPO")}
    assert set(rows) == {"PPOKFAC", "PPOSGD"} and all(int(r[1]) == 4096 for r in rows.values())
    # Pendulum's (64, 64) actor and critic: 3 -> 64 -> 64 -> 1, and log_std
    params = 2 * (3 * 64 + 64 + 64 * 64 + 64 + 64 + 1) + 1
    assert int(rows["PPOSGD"][6]) == int(rows["PPOKFAC"][6]) == 4 * params
    # Adam: two moments per parameter, and a float32 step count per parameter tensor (13)
    assert int(rows["PPOSGD"][5]) == 2 * 4 * params + 4 * 13

    # K-FAC, the actor: per layer A and G with their eigenvectors and eigenvalues; log_std's [1] (value and eigenvalue)
    # and 1 x 1 G, stepped by its damping (PPOKFAC's default for MlpPolicy): its value, never decomposed; a momentum
    # buffer per parameter. Adam, the critic (PPOKFAC's default fit): two moments per parameter, a step per tensor (6)
    def layer(inputs: int, outputs: int) -> int:
        return 2 * (inputs + 1) ** 2 + (inputs + 1) + 2 * outputs**2 + outputs

    actor_params = critic_params = (params - 1) // 2
    actor_params += 1  # log_std
    factors = layer(3, 64) + layer(64, 64) + layer(64, 1) + 2 + 1
    assert int(rows["PPOKFAC"][5]) == 4 * (factors + actor_params) + 2 * 4 * critic_params + 4 * 6


def test_the_train_time_benchmark_s_float64_contenders_decompose_every_factor_in_float64():
    bench = _module("bench_train_time")
    from sb3_kfac import PPOKFAC

    for name in ("PPOKFAC-f64", "PPOKFAC-report-f64"):
        cls, kwargs = bench.SETTINGS[name]
        model = cls("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)
        optimizers = [model.kfac_optimizer] + ([model.critic_optimizer] if model.critic_fit == "kfac" else [])
        assert cls is PPOKFAC and all(opt.float32_eigh_dim is None for opt in optimizers)
        assert (model.critic_fit == "joint") == (name == "PPOKFAC-report-f64")
    command = [sys.executable, str(BENCHMARKS / "bench_train_time.py"), "--env", "Pendulum-v1", "--iterations", "1"]
    command += ["--warmup", "1", "--settings", "PPOKFAC", "PPOKFAC-f64", "PPOKFAC-adam-critic-5x512", "PPOSGD"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    assert "ratio PPOKFAC/PPOSGD" in done.stdout and "ratio PPOKFAC-f64/PPOSGD" in done.stdout
    assert "ratio PPOKFAC-adam-critic-5x512/PPOSGD" in done.stdout


def test_the_learning_tests_script_measures_a_case_as_its_test_does():
    """benchmarks/learning_tests.py re-measures tests/test_learning.py's thresholds: its identity and threshold cases,
    seed 0, are the tests' models and measures (at budgets where a different setting gives a different return)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.envs import IdentityEnv
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_kfac import ACKTR, PPOSGD

    learning_tests = _module("learning_tests")
    env = DummyVecEnv([lambda: Monitor(IdentityEnv(4))])
    model = ACKTR("MlpPolicy", env, gamma=0.4, seed=0, n_steps=16).learn(160)
    expected, _ = evaluate_policy(model, env, n_eval_episodes=20)
    measured = learning_tests.identity_case("discrete", budget=160)(ACKTR, 0, dict(n_steps=16))
    assert measured == pytest.approx(expected)
    model = PPOSGD("MlpPolicy", make_vec_env("CartPole-v1", n_envs=8, seed=0), n_steps=128, seed=0).learn(2048)
    expected = np.mean([episode["r"] for episode in model.ep_info_buffer])
    assert learning_tests.threshold_case("CartPole-v1", budget=2048)(PPOSGD, 0, {}) == pytest.approx(expected)


def test_the_learning_tests_script_names_the_cases_it_knows(monkeypatch, capsys):
    learning_tests = _module("learning_tests")
    monkeypatch.setattr(sys, "argv", ["learning_tests.py", "--algo", "ppokfac", "--cases", "cartpole,humanoid"])
    with pytest.raises(SystemExit):
        learning_tests.main()
    assert "--cases: unknown ['humanoid']; allowed: cartpole, inverted_pendulum" in capsys.readouterr().err


def test_the_report_reads_only_its_own_sweep_s_settings(tmp_path):
    """The ablation's runs share the results folder: the report's page must not count them among its settings."""
    for variant in ("default", "kfac_critic_5+delta_0.02"):
        name = f"ppokfac__Hopper-v5__{variant}__1000k__s0"
        (tmp_path / f"{name}.csv").write_text("timesteps,mean_return\n2048,1.0\n")
        summary = dict(algo="ppokfac", variant=variant, env="Hopper-v5", seed=0, n_timesteps=1_000_000, final_return=1.0)
        (tmp_path / f"{name}.json").write_text(json.dumps(summary))
    assert set(report.load(tmp_path)) == {("ppokfac", v, "Hopper-v5") for v in ("default", "kfac_critic_5+delta_0.02")}
    spec = tmp_path / "report.yml"
    spec.write_text("groups:\n  g:\n    algos: [ppokfac]\n    envs: [Hopper-v5]\n    seeds: [0]\n    n_timesteps: 1000000\n")
    only = {(run.algo, run.variant) for run in sweep.load_sweep(spec, None)}
    assert set(report.load(tmp_path, only)) == {("ppokfac", "default", "Hopper-v5")}


def test_the_critic_fit_benchmark_s_targets_are_sb3_s_gae_returns():
    """benchmarks/critic_fit.py computes each batch's value targets itself: they must be what SB3's RolloutBuffer
    computes from the same values, rewards, episode starts and last done."""
    from gymnasium import spaces
    from stable_baselines3.common.buffers import RolloutBuffer

    critic_fit = _module("critic_fit")
    rng = np.random.default_rng(0)
    n = 64
    rewards, values = rng.normal(size=n).astype(np.float32), rng.normal(size=n).astype(np.float32)
    starts = (rng.random(n) < 0.1).astype(np.float32)
    starts[0] = 1.0
    buffer = RolloutBuffer(n, spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (1,)), gamma=0.99, gae_lambda=0.95)
    for t in range(n):
        buffer.add(
            np.zeros((1, 2)),
            np.zeros((1, 1)),
            rewards[t : t + 1],
            starts[t : t + 1],
            torch.tensor([values[t]]),
            torch.zeros(1),
        )
    for last_done in (0.0, 1.0):
        buffer.compute_returns_and_advantage(torch.tensor([0.7]), np.array([last_done]))
        ours = critic_fit.gae_returns(values.astype(np.float64), 0.7, rewards, starts, last_done)
        np.testing.assert_allclose(ours, buffer.returns[:, 0], rtol=1e-5, atol=1e-5)


def test_the_train_time_benchmark_s_adam_critics_are_fitted_as_named():
    bench = _module("bench_train_time")
    expected = {"PPOKFAC-adam-critic": (10, 64, 3e-4), "PPOKFAC-adam-critic-10x512": (10, 512, 2e-3)}
    expected["PPOKFAC-adam-critic-5x512"] = (5, 512, 3e-3)
    for name, (epochs, batch, lr) in expected.items():
        cls, kwargs = bench.SETTINGS[name]
        model = cls("MlpPolicy", "Pendulum-v1", n_steps=64, **kwargs)
        assert isinstance(model.critic_optimizer, torch.optim.Adam)
        assert (model.n_critic_epochs, model.critic_batch_size) == (epochs, batch)
        assert model.critic_optimizer.param_groups[0]["lr"] == pytest.approx(lr)


def test_the_train_time_benchmark_s_phases_split_train_into_the_actor_s_steps_and_the_critic_s_fit(monkeypatch):
    """--phases: the actor's steps and the critic's fit are disjoint parts of train(), the eigendecompositions a part
    of them; a joint critic has no fit of its own, and a background thread's decompositions are off the clock (only
    the first step, which has no decomposition to wait for, decomposes on the critical path)."""
    import sb3_kfac.common.kfac_update as kfac_update
    from sb3_kfac.kfac.factors import Factor

    bench = _module("bench_train_time")
    for name in ("kfac_step", "fit_critic"):  # restored at teardown
        monkeypatch.setattr(kfac_update, name, getattr(kfac_update, name))
    monkeypatch.setattr(Factor, "decompose", Factor.decompose)
    phase_times = bench.PhaseTimes()
    phase_times.install()
    measured = {}
    for name in ("PPOKFAC", "PPOKFAC-report", "PPOKFAC-async"):
        cls, kwargs = bench.SETTINGS[name]
        model = cls("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **kwargs)
        phases: list[dict[str, float]] = []
        times = bench.timed_train(model, phase_times, phases)
        model.learn(3 * 64)
        assert len(phases) == len(times) == 3
        measured[name] = phases
        for totals, total in zip(phases, times):
            assert totals.get("actor K-FAC steps", 0.0) + totals.get("critic fit", 0.0) <= total
    for totals in measured["PPOKFAC"]:
        assert totals["actor K-FAC steps"] > 0 and totals["critic fit"] > 0
    # the critic's 5 steps refresh its factors at every second step: in each train(), as the actor's first step does
    assert all(totals["eigendecompositions"] > 0 for totals in measured["PPOKFAC"])
    assert all("critic fit" not in totals for totals in measured["PPOKFAC-report"])
    first, *later = measured["PPOKFAC-async"]
    assert first["eigendecompositions"] > 0 and all("eigendecompositions" not in totals for totals in later)
    assert phase_times.current is None  # nothing is attributed outside train()


def test_the_update_benchmark_times_humanoid_s_wide_policy_beside_hopper_s():
    command = [sys.executable, str(BENCHMARKS / "bench_kfac_update.py"), "--batch", "64", "--rounds", "1", "--updates", "2"]
    done = subprocess.run([*command, "--policies", "hopper", "humanoid"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]

    def mlp(inputs: int, sizes: list[int], outputs: int) -> int:
        widths = [inputs, *sizes, outputs]
        return sum(a * b + b for a, b in zip(widths, widths[1:]))

    # actor and critic, and the state-independent log_std; Hopper: 11 observations, 3 actions; Humanoid: 348, 17
    hopper = mlp(11, [64, 64], 3) + mlp(11, [64, 64], 1) + 3
    humanoid = mlp(348, [256, 256], 17) + mlp(348, [256, 256], 1) + 17
    assert f"MlpPolicy Hopper-v5 (64, 64), {hopper} parameters" in done.stdout
    assert f"MlpPolicy Humanoid-v5 (256, 256), {humanoid} parameters" in done.stdout
    assert done.stdout.count("ratio K-FAC/Adam") == 2
    # Adam's update on Hopper's policy, 64 samples: the forward products, and backward the weights' gradients and the
    # inputs' gradients of every layer but the first two (the observations need none); two FLOPs per multiply-add
    layers = [(11, 64), (64, 64), (64, 3), (11, 64), (64, 64), (64, 1)]
    forward = sum(i * o for i, o in layers)
    backward = forward + sum(i * o for i, o in layers if i != 11)
    assert f"Adam {2 * 64 * (forward + backward) / 1e6:.1f} M" in done.stdout


def test_the_trust_region_benchmark_reads_each_update_s_kl_once():
    """benchmarks/trust_region_kl.py: one KL per update that took a step, as KL(π_old ‖ π_new) computed here from the
    policy before and after each train(); the summary's fractions and median against a count done by hand."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from torch.distributions import kl_divergence

    from sb3_kfac import PPOKFAC

    trust_region_kl = _module("trust_region_kl")
    model = PPOKFAC("MlpPolicy", make_vec_env("CartPole-v1", n_envs=2, seed=0), n_steps=32, n_epochs=1, seed=0)
    measured = []
    train = model.train

    def measured_train() -> None:
        observations = torch.as_tensor(model.rollout_buffer.observations.reshape(64, -1))
        with torch.no_grad():
            before = model.policy.get_distribution(observations).distribution.probs.clone()
        train()
        with torch.no_grad():
            after = model.policy.get_distribution(observations).distribution.probs
        if not torch.isnan(torch.as_tensor(model.rollout_buffer.advantages)).any():  # the skipped update has none
            old, new = (torch.distributions.Categorical(probs=p) for p in (before, after))
            measured.append(kl_divergence(old, new).mean().item())

    model.train = measured_train

    class SkipSecond(BaseCallback):  # NaN advantages in the second rollout: its step is skipped
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.rollouts = getattr(self, "rollouts", 0) + 1
            if self.rollouts == 2:
                self.model.rollout_buffer.advantages[:] = np.nan

    callback = trust_region_kl.UpdateKL()
    model.learn(32 * 2 * 4, callback=[SkipSecond(), callback])
    assert len(measured) == 3 and len(callback.kls) == 3  # four updates, one skipped, the last read at the end
    # float32 KLs of 1e-6 to 1e-3, from log-probabilities there and probabilities here; one update off would be far off
    assert callback.kls == pytest.approx(measured, rel=1e-2, abs=1e-8)
    empty = trust_region_kl.kl_summary([], delta=0.01)
    assert all(np.isnan(v) for v in empty.values())
    summary = trust_region_kl.kl_summary([0.005, 0.01, 0.03, 0.06], delta=0.01)
    assert summary == {"median_over_delta": pytest.approx(2.0), "above_2_delta": 0.5, "above_5_delta": 0.25, "max": 0.06}


def test_the_kl_prediction_benchmark_s_linearized_kl_is_the_gaussians_kl_for_a_small_change():
    """½ΔθᵀFΔθ by a Jacobian-vector product against torch's closed-form KL between the Gaussians before and after a
    small change of every parameter: the KL is quadratic near zero, so the two agree to the change's order."""
    kl_prediction = _module("kl_prediction")
    from sb3_kfac import ACKTR

    model = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, policy_kwargs=dict(log_std_init=-0.5))
    obs = torch.randn(256, 3)
    torch.manual_seed(1)
    before = [p.detach().clone() for p in model.policy.parameters()]
    after = [b + 1e-4 * torch.randn_like(b) for b in before]  # the KL's third-order part is then about 0.1% of it
    linearized = kl_prediction._linearized_kl(model, obs, before, after)
    for p, value in zip(model.policy.parameters(), before):
        assert torch.equal(p.detach(), value)  # the policy's own parameters are left alone
    copy.deepcopy(model)  # and its action distribution holds no forward-mode tensors
    distributions = []
    for params in (before, after):
        with torch.no_grad():
            for p, value in zip(model.policy.parameters(), params):
                p.copy_(value)
            gaussian = model.policy.get_distribution(obs).distribution
            # in float64: a KL this small is a difference of terms near ½, which float32 rounds to about 1%
            distributions.append(torch.distributions.Normal(gaussian.mean.double(), gaussian.scale.double()))
    exact = float(torch.distributions.kl_divergence(*distributions).sum(dim=1).mean())
    assert exact > 0
    assert linearized == pytest.approx(exact, rel=3e-3)
