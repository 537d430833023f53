"""rl-zoo3 integration: the CLI's train and enjoy, every packaged YAML entry, -optimize, wrappers, bad input."""

from __future__ import annotations

import argparse
import csv
import inspect
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any
from unittest import mock

import gymnasium as gym
import pytest
import yaml
from rl_zoo3.utils import ALGOS
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecCheckNan, VecFrameStack, VecNormalize, VecTransposeImage

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD
from sb3_kfac.common.kfac_update import KFACAlgorithm
from sb3_kfac.zoo import ALGORITHMS, hyperparams_path
from sb3_kfac.zoo.cli import main
from sb3_kfac.zoo.exp_manager import KFACExperimentManager

REPO = Path(__file__).resolve().parent.parent
REPORT_MUJOCO = [
    "HalfCheetah",
    "Hopper",
    "Walker2d",
    "Reacher",
    "Swimmer",
    "InvertedPendulum",
    "InvertedDoublePendulum",
    "Ant",
    "Humanoid",
]
CLASSES = {"ppokfac": PPOKFAC, "acktr": ACKTR, "pposgd": PPOSGD}
# a tiny budget: 64 steps per update (PPOSGD: one minibatch of 64)
TINY = ["-n", "128", "-params", "n_steps:64"]


def _entries(algo: str) -> dict[str, dict[str, Any]]:
    with open(hyperparams_path(algo)) as file:
        return yaml.safe_load(file)


def _manager(algo: str, env_id: str, log_folder: Path, **kwargs: Any) -> KFACExperimentManager:
    """The manager rl-zoo3's train() builds, with what these tests need of its arguments."""
    return KFACExperimentManager(
        argparse.Namespace(algo=algo, env=env_id),
        algo,
        env_id,
        str(log_folder),
        eval_freq=-1,
        seed=0,
        verbose=0,
        log_interval=-1,
        **kwargs,
    )


def _conf(tmp_path: Path, env_id: str, **entry: Any) -> Path:
    """A user's hyperparameter file with one entry."""
    conf = tmp_path / "conf.yml"
    conf.write_text(yaml.safe_dump({env_id: {"policy": "MlpPolicy", **entry}}))
    return conf


def _run_dir(log_folder: Path, algo: str, env_id: str) -> Path:
    runs = sorted((log_folder / algo).glob(f"{env_id}_*"))
    assert len(runs) == 1, runs
    return runs[0]


@pytest.mark.parametrize("algo", ["ppokfac", "acktr", "pposgd"])
def test_cli_train_then_enjoy(algo, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the default log folder `logs`, where enjoy looks by default
    main(
        ["train", "--algo", algo, "--env", "CartPole-v1", *TINY, "--seed", "3", "--eval-freq", "64", "--save-freq", "64"]
        + ["--eval-episodes", "1", "-tb", "tb", "--progress", "--device", "cpu"]
    )
    run = _run_dir(tmp_path / "logs", algo, "CartPole-v1")
    model = CLASSES[algo].load(run / "CartPole-v1.zip")
    assert type(model) is CLASSES[algo]
    assert model.n_steps == 64 and model.num_timesteps == 128 and model.seed == 3
    # the packaged entry was used: its settings, not SB3's defaults, are in the saved config
    config = dict(yaml.load((run / "CartPole-v1" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    expected = _entries(algo)["CartPole-v1"]
    assert {k: v for k, v in config.items() if k != "n_steps"} == {k: v for k, v in expected.items() if k != "n_steps"}
    assert sorted(p.name for p in run.glob("rl_model_*_steps.zip")) == ["rl_model_128_steps.zip", "rl_model_64_steps.zip"]
    assert (run / "best_model.zip").is_file() and (run / "evaluations.npz").is_file()
    tb_runs = list((tmp_path / "tb" / "CartPole-v1").glob(f"{CLASSES[algo].__name__}_*"))
    assert len(tb_runs) == 1 and any(p.name.startswith("events.out.tfevents") for p in tb_runs[0].iterdir())

    capsys.readouterr()
    main(["enjoy", "--algo", algo, "--env", "CartPole-v1", "--no-render", "-n", "600", "--deterministic"])
    out = capsys.readouterr().out
    assert f"Loading {os.path.join('logs', algo, run.name, 'CartPole-v1.zip')}" in out
    assert "Episode Reward" in out  # a policy played whole episodes


@pytest.mark.parametrize("algo", ["ppokfac", "acktr"])
def test_the_critic_s_settings_come_through_params(algo, tmp_path):
    params = ["critic_fit:'kfac'", "critic_kfac_kwargs:dict(damping=0.2)", "n_critic_epochs:3"]
    main(["train", "--algo", algo, "--env", "CartPole-v1", *TINY, *params, "-f", str(tmp_path)])
    model = CLASSES[algo].load(_run_dir(tmp_path, algo, "CartPole-v1") / "CartPole-v1.zip")
    assert model.critic_fit == "kfac" and model.n_critic_epochs == 3
    assert model.critic_optimizer.param_groups[0]["damping"] == 0.2
    assert model.critic_optimizer.steps == 3 * 2  # two updates of three critic steps


def test_console_script_and_module(tmp_path):
    """`sb3-kfac` (the console script) and `python -m sb3_kfac.zoo`, in their own processes, with subprocess envs."""
    script = Path(sys.executable).parent / "sb3-kfac"
    assert script.is_file(), "the console script is missing: install the package (pip install -e '.[tests]')"
    common = ["--algo", "acktr", "--env", "Pendulum-v1", *TINY, "--eval-freq", "-1", "-f", str(tmp_path)]
    subprocess.run([str(script), "train", *common, "--vec-env", "subproc", "--seed", "1"], check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "sb3_kfac.zoo", "train", *common], check=True, capture_output=True)
    runs = sorted((tmp_path / "acktr").glob("Pendulum-v1_*"))
    assert [r.name for r in runs] == ["Pendulum-v1_1", "Pendulum-v1_2"]
    for run in runs:
        model = ACKTR.load(run / "Pendulum-v1.zip")
        assert model.num_timesteps == 4 * 64  # the entry's 4 environments, one update of 64 steps each
        assert (run / "Pendulum-v1" / "vecnormalize.pkl").is_file()  # normalize: true
    result = subprocess.run([str(script), "enjoy", *common[:4], "-f", str(tmp_path), "--no-render", "-n", "5"], text=True)
    assert result.returncode == 0


def test_algorithms_are_registered_in_rl_zoo3():
    from rl_zoo3 import hyperparams_opt

    for name, cls in ALGORITHMS.items():
        assert ALGOS[name] is cls
        assert name in hyperparams_opt.HYPERPARAMS_SAMPLER and name in hyperparams_opt.HYPERPARAMS_CONVERTER


def _all_entries() -> list[tuple[str, str]]:
    return [(algo, key) for algo in ALGORITHMS for key in _entries(algo)]


@pytest.mark.parametrize(("algo", "key"), _all_entries(), ids=[f"{a}-{k}" for a, k in _all_entries()])
def test_every_yaml_entry_builds_its_model_and_env(algo, key, tmp_path):
    env_id = "PongNoFrameskip-v4" if key == "atari" else key
    entry = _entries(algo)[key]
    manager = _manager(algo, env_id, tmp_path)
    model, _ = manager.setup_experiment()
    try:
        assert type(model) is CLASSES[algo]
        assert model.n_steps == entry["n_steps"] and model.n_envs == entry.get("n_envs", 1)
        assert manager.n_timesteps == int(entry["n_timesteps"])
        assert isinstance(model.get_vec_normalize_env(), VecNormalize) == bool(entry.get("normalize", False))
        for name in ("gamma", "gae_lambda", "n_epochs", "ent_coef", "vf_coef", "batch_size", "normalize_advantage"):
            if name in entry:
                assert getattr(model, name) == entry[name], name
        lr = entry["learning_rate"]
        initial_lr = float(lr.split("_")[1]) if isinstance(lr, str) else lr
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(initial_lr)
        if isinstance(model, KFACAlgorithm):
            given = entry.get("kfac_kwargs", {})
            # "auto" (PPOKFAC's and ACKTR's): MlpPolicy's log_std on a Box action space by its gradient over 0.2, else
            # exact blocks
            gaussian = isinstance(model.action_space, gym.spaces.Box) and not model.use_sde
            auto = dict(free_curvature="damping", free_damping=0.2) if gaussian else dict(free_curvature="exact")
            resolved = auto if "free_curvature" not in given else {}
            assert model.kfac_kwargs == {**type(model).kfac_defaults(), **given, **resolved}
            assert model.adaptive_lr == entry.get("adaptive_lr", True)
            assert model.adaptive_lr_kwargs == {**type(model).adaptive_lr_defaults(), **entry.get("adaptive_lr_kwargs", {})}
            # "auto": Atari's CNN is shared by actor and critic, so the two are fitted jointly
            assert model.critic_fit == entry.get("critic_fit", "joint" if key == "atari" else type(model).auto_critic_fit)
        hidden = [m.out_features for m in model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")]
        if key == "atari":
            assert model.observation_space.shape == (4, 84, 84)
            assert isinstance(model.env, VecTransposeImage) and isinstance(model.env.venv, VecFrameStack)
        else:
            assert hidden == ([256, 256] if key.startswith("Humanoid") else [64, 64])
            assert model.observation_space.shape == gym.spec(env_id).make().observation_space.shape
        model.predict(model.env.reset())  # the wrappers run (Atari's frame warping needs OpenCV, in the atari extra)
    finally:
        model.env.close()


@pytest.mark.parametrize("algo", ["ppokfac", "acktr", "pposgd"])
def test_yaml_files_cover_the_report(algo):
    entries = _entries(algo)
    for env in REPORT_MUJOCO:
        v4, v5 = entries[f"{env}-v4"], entries[f"{env}-v5"]
        assert v4 is v5  # one entry through a YAML anchor, not a copy
        assert v5["normalize"] is True and v5["policy"] == "MlpPolicy"
        if algo == "pposgd":
            assert (v5["n_steps"], v5["batch_size"], v5["n_epochs"], v5["clip_range"]) == (2048, 64, 10, 0.2)
            assert v5["learning_rate"] == ("lin_1e-4" if env == "Humanoid" else "lin_3e-4")
        else:
            assert v5["n_steps"] == 2048 and v5["learning_rate"] == 0.03
            # each algorithm's trust region from its ablation; the report's is report_settings()
            trust_region = CLASSES[algo].trust_region
            assert v5["adaptive_lr_kwargs"] == {"delta": trust_region}
            assert v5.get("kfac_kwargs", {}).get("kl_clip", trust_region) == trust_region
            if algo == "ppokfac":
                assert v5["n_epochs"] == 2 and v5["batch_size"] is None  # two whole-batch K-FAC steps
    assert {"CartPole-v1", "Pendulum-v1", "atari"} <= set(entries)
    assert entries["atari"]["policy"] == "CnnPolicy"


def test_the_wheel_ships_the_yaml_and_the_console_script(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        entry_points = next(archive.read(n).decode() for n in names if n.endswith("entry_points.txt"))
    assert {f"sb3_kfac/zoo/hyperparams/{algo}.yml" for algo in ALGORITHMS} <= names
    assert "sb3-kfac = sb3_kfac.zoo.cli:main" in entry_points


def _spy_init_kfac():
    original = KFACAlgorithm._init_kfac
    return mock.patch.object(KFACAlgorithm, "_init_kfac", autospec=True, side_effect=original)


@pytest.mark.parametrize("algo", ["ppokfac", "acktr"])
def test_optimize_two_tiny_trials(algo, tmp_path):
    kfac_kwargs = {"weight_decay": 0.0123, "damping": 0.5}
    conf = _conf(tmp_path, "CartPole-v1", n_timesteps=256, learning_rate=0.03, kfac_kwargs=kfac_kwargs)
    with _spy_init_kfac() as spy:
        main(
            ["train", "--algo", algo, "--env", "CartPole-v1", "-f", str(tmp_path), "-conf", str(conf), "-optimize"]
            + ["--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "1", "--no-optim-plots", "--seed", "0"]
        )
    (report,) = (tmp_path / algo).glob("report_CartPole-v1_2-trials-256-*.csv")
    with open(report) as file:
        trials = list(csv.DictReader(file))
    assert [t["state"] for t in trials] == ["COMPLETE", "COMPLETE"]
    knobs = {"params_learning_rate", "params_delta", "params_damping", "params_kl_clip", "params_n_steps_pow"}
    assert knobs <= set(trials[0]) and (algo == "acktr") == ("params_n_epochs" not in trials[0])
    # each trial's model got the sampled knobs, merged into the entry's kfac_kwargs (weight_decay kept)
    signature = inspect.signature(KFACAlgorithm._init_kfac)
    seen = [signature.bind(*call.args, **call.kwargs).arguments for call in spy.call_args_list]
    assert len(seen) == 2
    for arguments, trial in zip(seen, trials):
        assert arguments["kfac_kwargs"]["weight_decay"] == 0.0123
        assert arguments["kfac_kwargs"]["damping"] == pytest.approx(float(trial["params_damping"]))
        assert arguments["kfac_kwargs"]["kl_clip"] == pytest.approx(float(trial["params_kl_clip"]))
        assert arguments["adaptive_lr_kwargs"] == {"delta": pytest.approx(float(trial["params_delta"]))}
        assert arguments["learning_rate"] == pytest.approx(float(trial["params_learning_rate"]))


@pytest.mark.parametrize("algo", ["ppokfac", "acktr", "pposgd"])
def test_yaml_wrappers(algo, tmp_path):
    """TimeFeatureWrapper (sb3-contrib) as env_wrapper, frame_stack, normalize with kwargs, a vec_env_wrapper."""
    conf = _conf(
        tmp_path,
        "Pendulum-v1",
        n_timesteps=128,
        n_steps=64,
        env_wrapper=["sb3_contrib.common.wrappers.TimeFeatureWrapper"],
        frame_stack=2,
        normalize="dict(norm_obs=True, norm_reward=False, clip_obs=5.0)",
        vec_env_wrapper="stable_baselines3.common.vec_env.VecCheckNan",
        **({"batch_size": 64} if algo == "pposgd" else {}),
    )
    manager = _manager(algo, "Pendulum-v1", tmp_path, config=str(conf), n_timesteps=128)
    model, _ = manager.setup_experiment()
    env = model.env
    assert isinstance(env, VecFrameStack) and isinstance(env.venv, VecNormalize) and isinstance(env.venv.venv, VecCheckNan)
    normalize = env.venv
    assert (normalize.norm_obs, normalize.norm_reward, normalize.clip_obs) == (True, False, 5.0)
    assert model.observation_space.shape == (2 * 4,)  # 3 observations + the time feature, stacked twice
    manager.learn(model)
    manager.save_trained_model(model)
    assert model.num_timesteps == 128
    assert (_run_dir(tmp_path, algo, "Pendulum-v1") / "Pendulum-v1" / "vecnormalize.pkl").is_file()


def test_a_users_conf_file_wins_and_rl_zoo3_algorithms_keep_theirs(tmp_path):
    conf = _conf(tmp_path, "CartPole-v1", n_timesteps=64, n_steps=32)
    assert _manager("ppokfac", "CartPole-v1", tmp_path).config == str(hyperparams_path("ppokfac"))
    assert _manager("ppokfac", "CartPole-v1", tmp_path, config=str(conf)).config == str(conf)
    assert Path(_manager("ppo", "CartPole-v1", tmp_path).config).parent.parent.name == "rl_zoo3"
    model, _ = _manager("ppokfac", "CartPole-v1", tmp_path, config=str(conf)).setup_experiment()
    assert model.n_steps == 32


def test_unknown_algo_gets_suggestions(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--algo", "ppokfak", "--env", "CartPole-v1"])
    assert "did you mean 'ppokfac'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["fit"])
    assert "unknown command 'fit'; allowed: ['enjoy', 'train']" in capsys.readouterr().err


def test_unknown_env_gets_rl_zoo3s_suggestion(tmp_path):
    with pytest.raises(ValueError, match="Hoper-v5 not found in gym registry, you maybe meant Hopper-v5"):
        main(["train", "--env", "Hoper-v5", "-f", str(tmp_path)])


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (["n_epoch:3"], "unknown hyperparameter 'n_epoch' (did you mean 'n_epochs'?)"),
        (["kfac_kwargs:dict(dampin=0.1)"], "unknown kfac_kwargs key 'dampin' (did you mean 'damping'?)"),
        (["adaptive_lr_kwargs:dict(detla=0.01)"], "unknown adaptive_lr_kwargs key 'detla' (did you mean 'delta'?)"),
        (["seed:4"], "'seed' is set by rl-zoo3's command line"),
        (["kfac_kwargs:0.1"], "kfac_kwargs must be a mapping"),
        (
            ["critic_fit:'kfac'", "critic_kfac_kwargs:dict(dampenig=0.9)"],
            "unknown critic_kfac_kwargs key 'dampenig' (did you mean 'dampening'?)",
        ),
    ],
)
@pytest.mark.fault(
    family="zoo",
    fault="an unknown or misspelt hyperparameter in the YAML or `-params`",
    outcome="`ValueError` naming it with the closest key, before any environment or folder is made",
)
def test_a_key_the_algorithm_does_not_accept_fails_before_anything_is_built(params, message, tmp_path):
    with (
        mock.patch.object(KFACExperimentManager, "create_envs") as create_envs,
        pytest.raises(ValueError, match=re.escape(message)),
    ):
        main(["train", "--algo", "ppokfac", "--env", "CartPole-v1", "-f", str(tmp_path), "-params", *params])
    create_envs.assert_not_called()
    assert not (tmp_path / "ppokfac").exists()


def test_an_unknown_key_in_a_yaml_file_is_named_with_its_file(tmp_path):
    conf = _conf(tmp_path, "CartPole-v1", n_timesteps=64, n_stpes=32)
    with pytest.raises(ValueError, match=rf"pposgd CartPole-v1 \({conf}\): unknown hyperparameter 'n_stpes'"):
        _manager("pposgd", "CartPole-v1", tmp_path, config=str(conf)).setup_experiment()


@pytest.mark.fault(
    family="zoo",
    fault="a run resumed (`-i`) or replayed (`enjoy --load-last-checkpoint`) from a checkpoint of a normalized environment",
    outcome="the checkpoints carry the VecNormalize statistics; the replay uses them",
)
def test_checkpoints_carry_the_vecnormalize_statistics_and_replay(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    main(
        ["train", "--algo", "ppokfac", "--env", "CartPole-v1", "-n", "128", "--save-freq", "64"]
        + ["-params", "n_steps:64", "normalize:True"]
    )
    run = _run_dir(tmp_path / "logs", "ppokfac", "CartPole-v1")
    assert sorted(p.name for p in run.glob("rl_model_vecnormalize_*.pkl")) == [
        "rl_model_vecnormalize_128_steps.pkl",
        "rl_model_vecnormalize_64_steps.pkl",
    ]
    assert (run / "CartPole-v1" / "vecnormalize.pkl").is_file()
    capsys.readouterr()
    main(["enjoy", "--algo", "ppokfac", "--env", "CartPole-v1", "--no-render", "-n", "300", "--load-last-checkpoint"])
    assert "rl_model_128_steps.zip" in capsys.readouterr().out


@pytest.mark.fault(
    family="zoo",
    fault="two runs started at once into one log folder",
    outcome="each gets its own `<env>_<id>` folder",
)
def test_two_runs_started_together_into_one_log_folder_get_folders_of_their_own(tmp_path):
    # both managers pick their run id before either creates its folder, as two runs launched at once
    first, second = _manager("ppokfac", "CartPole-v1", tmp_path), _manager("ppokfac", "CartPole-v1", tmp_path)
    assert first.save_path == second.save_path  # rl-zoo3's pick
    first.create_log_folder()
    second.create_log_folder()
    assert first.save_path != second.save_path
    assert sorted(p.name for p in (tmp_path / "ppokfac").iterdir()) == ["CartPole-v1_1", "CartPole-v1_2"]


@pytest.mark.fault(
    family="zoo",
    fault="a run resumed with `-i`, with the entry's settings or with changed ones in `-params`",
    outcome=(
        "the same settings resume the saved state, the adapted learning rate included; changed ones take effect in "
        "the optimizer and are what the model saves"
    ),
)
def test_resuming_with_i_keeps_the_adapted_rate_and_applies_what_is_changed(tmp_path):
    base = ["train", "--algo", "ppokfac", "--env", "CartPole-v1", "-f", str(tmp_path), "-n", "128", "--seed", "0"]
    main([*base, "-params", "n_steps:64"])
    first = _run_dir(tmp_path, "ppokfac", "CartPole-v1") / "CartPole-v1.zip"
    adapted = PPOKFAC.load(first).policy.optimizer.param_groups[0]["lr"]
    assert adapted != 0.03

    def resumed(*params: str) -> PPOKFAC:
        runs = set((tmp_path / "ppokfac").iterdir())
        main([*base, "-i", str(first), "-n", "64", "-params", "n_steps:64", *params])
        (new,) = set((tmp_path / "ppokfac").iterdir()) - runs
        return PPOKFAC.load(new / "CartPole-v1.zip")

    same = resumed()
    assert same.lr_schedule(1.0) == 0.03 and same.policy.optimizer.param_groups[0]["lr"] != 0.03  # adapted, resumed
    changed = resumed("learning_rate:0.01", "kfac_kwargs:dict(damping=0.3)")
    assert changed.kfac_kwargs["damping"] == 0.3 and changed.policy.optimizer.param_groups[0]["damping"] == 0.3
    assert changed.lr_schedule(1.0) == 0.01


def test_a_trust_region_annealed_in_the_yaml_is_sb3_s_linear_schedule(tmp_path):
    conf = _conf(tmp_path, "Pendulum-v1", n_timesteps=128, n_steps=64, adaptive_lr_kwargs={"delta": "lin_0.02"})
    model, _ = _manager("ppokfac", "Pendulum-v1", tmp_path, config=str(conf)).setup_experiment()
    delta = model.adaptive_lr_kwargs["delta"]
    assert isinstance(delta, LinearSchedule) and [delta(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([0.02, 0.01, 0.0])
    conf = _conf(tmp_path, "Pendulum-v1", n_timesteps=128, n_steps=64, adaptive_lr_kwargs={"delta": "cos_0.02"})
    with pytest.raises(ValueError, match=r"invalid adaptive_lr_kwargs delta 'cos_0.02'; allowed: a number, or 'lin_<start>'"):
        _manager("ppokfac", "Pendulum-v1", tmp_path, config=str(conf)).setup_experiment()


@pytest.mark.parametrize("flag", ["-h", "--help"])
def test_help_prints_the_usage_and_succeeds(flag, capsys):
    main([flag])  # no SystemExit: a help request is no error
    out = capsys.readouterr().out
    assert out.startswith("usage: sb3-kfac {train,enjoy}") and "`sb3-kfac train --help` lists every option" in out
