"""save/load restores the parameters, the K-FAC state and the adapted learning rate, and training continues."""

import copy
import re
import warnings

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import LinearSchedule, set_random_seed

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD, KFACOptimizer

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def kfac_state(model):
    opt = model.policy.optimizer
    factors = {
        name: [(f.value, f.eigvecs, f.eigvals) for f in pair]
        for name, pair in opt.factors.items()
        if pair[1].value is not None
    }
    momentum = {id_: state["momentum_buffer"] for id_, state in enumerate(opt.state.values())}
    return factors, momentum, opt.param_groups[0]["lr"], opt.steps


def assert_same_tensors(a, b):
    if isinstance(a, torch.Tensor):
        torch.testing.assert_close(a.cpu(), b.cpu(), rtol=0, atol=0)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same_tensors(a[key], b[key])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same_tensors(x, y)
    else:
        assert a == b


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("algo, eigh_async", [(PPOKFAC, False), (ACKTR, False), (PPOKFAC, True)])
def test_round_trip_restores_kfac_state_and_continues_identically(algo, eigh_async, device, tmp_path):
    """With eigh_async the decompositions in flight, of the actor's and the critic's optimizer, are in the zip."""
    kfac_kwargs = dict(inv_update_freq=3, eigh_async=eigh_async)
    critic_kfac_kwargs = dict(eigh_async=eigh_async)
    model = algo(
        "MlpPolicy",
        "Pendulum-v1",
        n_steps=128,
        seed=0,
        device=device,
        kfac_kwargs=kfac_kwargs,
        critic_fit="kfac",
        critic_kfac_kwargs=critic_kfac_kwargs,
    )
    model.learn(4 * 128)  # 4 steps (PPOKFAC: 8) with eigenbases every 3: stale ones are in use
    pending = model.kfac_optimizer.state_dict()["kfac"]["pending_decompositions"]
    assert (pending is not None) == eigh_async  # decompositions in flight to save
    assert model.policy.optimizer.param_groups[0]["lr"] != 0.03  # adapted
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", device=device)

    assert_same_tensors(kfac_state(model), kfac_state(loaded))
    assert_same_tensors(model.policy.state_dict(), loaded.policy.state_dict())
    assert loaded.kl_after_update == model.kl_after_update
    assert loaded.kfac_kwargs == model.kfac_kwargs

    # the same rollout and random numbers: the next update is the same, so training continued with the state
    loaded.rollout_buffer = copy.deepcopy(model.rollout_buffer)
    loaded._current_progress_remaining = model._current_progress_remaining
    for m in (model, loaded):
        m.set_logger(model.logger)
        set_random_seed(7)  # numpy shuffles the batch, torch samples the Fisher's actions
        m.train()
    assert_same_tensors(model.policy.state_dict(), loaded.policy.state_dict())
    assert_same_tensors(kfac_state(model), kfac_state(loaded))
    for m in (model, loaded):
        assert m.kfac_optimizer.eigh_async == m.critic_optimizer.eigh_async == eigh_async
    assert_same_tensors(model.critic_optimizer.state_dict(), loaded.critic_optimizer.state_dict())


def test_learning_continues_after_load_with_the_adapted_rate(tmp_path):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=128, seed=0, adaptive_lr_kwargs=dict(delta=10.0))
    model.learn(2 * 128)
    model.save(tmp_path / "model.zip")
    loaded = PPOKFAC.load(tmp_path / "model.zip", env=model.get_env())
    assert loaded.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.03 * 1.5**2)
    loaded.learn(2 * 128, reset_num_timesteps=False)
    # always below the band: two more increases, none for the loaded model's earlier updates
    assert loaded.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.03 * 1.5**4)
    assert loaded.policy.optimizer.steps == 8


def test_pposgd_round_trip(tmp_path):
    model = PPOSGD("MlpPolicy", "Pendulum-v1", n_steps=128, batch_size=64, seed=0)
    model.learn(256)
    model.save(tmp_path / "model.zip")
    loaded = PPOSGD.load(tmp_path / "model.zip")
    assert_same_tensors(model.policy.state_dict(), loaded.policy.state_dict())
    assert loaded.lr_schedule(0.5) == pytest.approx(1.5e-4)


@pytest.mark.fault(
    family="numerical",
    fault="inf returns and NaN advantages in a rollout",
    outcome="the update is skipped; the parameters and the saved file are those of before, finite",
)
def test_a_numerical_failure_never_reaches_the_parameters_or_the_file(tmp_path, caplog):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0)
    model.learn(64)
    before = copy.deepcopy(model.policy.state_dict())

    class Poison(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.model.rollout_buffer.returns[3] = np.inf
            self.model.rollout_buffer.advantages[5] = np.nan

    with caplog.at_level("WARNING"):
        model.learn(64, callback=Poison(), reset_num_timesteps=False)
    assert "step skipped" in caplog.text
    assert model.policy.optimizer.skipped_steps == 2  # both epochs
    assert_same_tensors(before, model.policy.state_dict())
    model.save(tmp_path / "model.zip")
    loaded = PPOKFAC.load(tmp_path / "model.zip")
    for name, tensor in loaded.policy.state_dict().items():
        assert torch.isfinite(tensor).all(), name
    for name, (a, g) in loaded.policy.optimizer.factors.items():
        for factor in (a, g):
            assert factor.value is None or torch.isfinite(factor.value).all(), name


@pytest.mark.parametrize(
    "algo, sb3_class, kwargs",
    [(PPOKFAC, "PPO", {}), (PPOKFAC, "PPO", dict(critic_fit="adam")), (ACKTR, "A2C", dict(critic_fit="kfac"))],
)
@pytest.mark.fault(
    family="saves",
    fault="sharing a model with someone who has plain SB3 (SB3's `PPO.load` of an sb3_kfac zip fails)",
    outcome="`save_sb3` writes a zip that SB3's `PPO.load` / `A2C.load` opens, predicts with and trains",
)
def test_save_sb3_writes_a_zip_that_plain_sb3_loads_predicts_and_trains(algo, sb3_class, kwargs, tmp_path):
    import stable_baselines3

    model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **kwargs)
    model.learn(128)
    # SB3's own load of an sb3_kfac zip fails (the K-FAC optimizer state is not Adam's): hence save_sb3
    model.save(tmp_path / "kfac.zip")
    with pytest.raises((KeyError, ValueError)):
        getattr(stable_baselines3, sb3_class).load(tmp_path / "kfac.zip")
    model.save_sb3(tmp_path / "plain.zip", learning_rate=1e-4)
    plain = getattr(stable_baselines3, sb3_class).load(tmp_path / "plain.zip", env=model.get_env())
    assert type(plain).__name__ == sb3_class and not hasattr(plain, "kfac_kwargs")
    assert isinstance(plain.policy.optimizer, torch.optim.Adam)
    assert_same_tensors(model.policy.state_dict(), plain.policy.state_dict())
    obs = np.stack([model.observation_space.sample() for _ in range(8)])
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], plain.predict(obs, deterministic=True)[0])
    plain.learn(128)  # and SB3 trains it, at the learning rate given
    assert plain.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)


@pytest.mark.parametrize(
    "algo, sb3_class, kwargs",
    [(PPOKFAC, "PPO", dict(critic_fit="joint")), (PPOKFAC, "PPO", dict(critic_fit="adam")), (ACKTR, "A2C", {})],
)
@pytest.mark.fault(
    family="saves",
    fault="`set_parameters` given a zip of plain SB3 (its optimizer state is Adam's or RMSprop's, not K-FAC's)",
    outcome=(
        "an error that says what the zip is and how to take its weights alone, before anything is written (SB3 loaded "
        "the policy, then failed on the optimizer)"
    ),
)
def test_parameters_of_a_plain_sb3_model_are_refused_whole_and_its_weights_load_alone(algo, sb3_class, kwargs, tmp_path):
    import stable_baselines3
    from stable_baselines3.common.save_util import load_from_zip_file

    sb3_model = getattr(stable_baselines3, sb3_class)("MlpPolicy", "Pendulum-v1", n_steps=64, seed=1)
    sb3_model.learn(64)
    sb3_model.save(tmp_path / "sb3.zip")
    model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **kwargs)
    model.learn(64)
    policy_before = copy.deepcopy(model.policy.state_dict())
    optimizer_before = copy.deepcopy(model.policy.optimizer.state_dict())
    with pytest.raises(ValueError, match=f"{algo.__name__}: the saved policy.optimizer is not a KFACOptimizer's"):
        model.set_parameters(tmp_path / "sb3.zip")
    with pytest.raises(ValueError, match="nothing was loaded"):
        model.set_parameters(tmp_path / "sb3.zip", exact_match=False)
    assert_same_tensors(model.policy.state_dict(), policy_before)
    assert_same_tensors(model.policy.optimizer.state_dict(), optimizer_before)

    _, params, _ = load_from_zip_file(tmp_path / "sb3.zip")
    model.set_parameters({"policy": params["policy"]}, exact_match=False)  # the way the error names
    assert_same_tensors(model.policy.state_dict(), sb3_model.policy.state_dict())
    assert_same_tensors(model.policy.optimizer.state_dict(), optimizer_before)
    model.learn(64)


@pytest.mark.fault(
    family="saves",
    fault="`load()` (or rl-zoo3's `-i`) given new K-FAC settings and learning rate",
    outcome=(
        "they take effect in the loaded optimizers, merged into the saved ones, and are what the model reports and re-saves"
    ),
)
@pytest.mark.parametrize("given_as", ["keywords", "custom_objects"])
def test_settings_given_to_load_take_effect_and_are_what_the_model_reports_and_saves(given_as, tmp_path):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, kfac_kwargs=dict(kl_clip=0.05), critic_fit="kfac")
    model.learn(128)
    adapted = model.policy.optimizer.param_groups[0]["lr"]
    model.save(tmp_path / "model.zip")

    resumed = PPOKFAC.load(tmp_path / "model.zip")  # nothing given: the saved state as it was
    assert resumed.policy.optimizer.param_groups[0]["lr"] == adapted
    assert resumed.policy.optimizer.param_groups[0]["damping"] == 1e-2

    given = dict(
        learning_rate=0.01,
        kfac_kwargs=dict(damping=0.2, stat_decay=0.9),
        critic_kfac_kwargs=dict(damping=0.3),
        adaptive_lr_kwargs=dict(delta=0.01),
    )
    if given_as == "keywords":
        changed = PPOKFAC.load(tmp_path / "model.zip", **given)
    else:  # SB3's way of replacing a saved attribute; a keyword given beside it wins, as in SB3
        changed = PPOKFAC.load(tmp_path / "model.zip", custom_objects={**given, "learning_rate": 0.5}, learning_rate=0.01)
    group = changed.policy.optimizer.param_groups[0]
    assert (group["lr"], group["damping"], group["kl_clip"]) == (0.01, 0.2, 0.05)  # kl_clip: the saved one, kept
    assert changed.policy.optimizer.stat_decay == 0.9
    assert changed.kfac_kwargs == {**model.kfac_kwargs, "damping": 0.2, "stat_decay": 0.9}
    assert changed.critic_optimizer.param_groups[0]["damping"] == 0.3
    assert changed.adaptive_lr_kwargs == {"delta": 0.01}
    assert_same_tensors(kfac_state(model)[0], kfac_state(changed)[0])  # the factors are the saved ones
    changed.save(tmp_path / "again.zip")
    again = PPOKFAC.load(tmp_path / "again.zip")
    assert again.kfac_kwargs == changed.kfac_kwargs and again.policy.optimizer.param_groups[0]["damping"] == 0.2


@pytest.mark.parametrize("algo, sb3_class", [(PPOKFAC, "PPO"), (ACKTR, "A2C")])
def test_rl_zoo3_s_enjoy_objects_load_quietly_and_freeze_the_policy_as_in_sb3(algo, sb3_class, tmp_path):
    import stable_baselines3

    # what rl_zoo3.enjoy and record_video give every model they load
    frozen = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    for cls in (getattr(stable_baselines3, sb3_class), algo):  # SB3 first: the behaviour to match
        kwargs = dict(batch_size=64) if cls.__name__ == "PPO" else {}
        model = cls("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **kwargs).learn(64)
        model.save(tmp_path / f"{cls.__name__}.zip")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loaded = cls.load(tmp_path / f"{cls.__name__}.zip", env=model.get_env(), custom_objects=frozen)
        # the actor does not move (a critic fitted apart keeps its own rate: learning_rate is the policy's)
        actor_before = {k: v.clone() for k, v in loaded.policy.state_dict().items() if "value" not in k}
        loaded.learn(128)
        assert loaded.learning_rate == 0.0 and loaded.policy.optimizer.param_groups[0]["lr"] == 0.0
        assert_same_tensors({k: v for k, v in loaded.policy.state_dict().items() if "value" not in k}, actor_before)
    with pytest.warns(UserWarning, match=r"settings given here replace the saved ones: learning_rate 0.01 \(saved: "):
        algo.load(tmp_path / f"{algo.__name__}.zip", learning_rate=0.01)  # as rl-zoo3's -i with another entry's rate


def test_the_saved_schedule_given_again_to_load_resumes_the_adapted_rate(tmp_path):
    with pytest.warns(UserWarning, match="only its initial value"):
        model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, learning_rate=LinearSchedule(0.03, 0.0, 1.0))
    model.learn(128)
    adapted = model.policy.optimizer.param_groups[0]["lr"]
    assert adapted != 0.03
    model.save(tmp_path / "model.zip")
    # rl-zoo3's -i builds a new schedule object for the entry's lin_0.03: the same schedule
    again = PPOKFAC.load(tmp_path / "model.zip", learning_rate=LinearSchedule(0.03, 0.0, 1.0))
    assert again.policy.optimizer.param_groups[0]["lr"] == adapted
    other = PPOKFAC.load(tmp_path / "model.zip", learning_rate=LinearSchedule(0.05, 0.0, 1.0))
    assert other.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.05)


@pytest.mark.parametrize("fit, saved_rate", [("kfac", 0.1), ("adam", 3e-3)])
def test_a_critic_learning_rate_given_to_load_is_the_one_the_critic_steps_with(fit, saved_rate, tmp_path):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, critic_fit=fit)
    model.learn(64)
    model.save(tmp_path / "model.zip")
    assert PPOKFAC.load(tmp_path / "model.zip").critic_optimizer.param_groups[0]["lr"] == saved_rate
    with pytest.warns(UserWarning, match=r"critic_learning_rate 1e-05 \(saved: "):
        loaded = PPOKFAC.load(tmp_path / "model.zip", critic_learning_rate=1e-5)
    assert loaded.critic_learning_rate == loaded.critic_optimizer.param_groups[0]["lr"] == 1e-5
    loaded.save(tmp_path / "again.zip")
    assert PPOKFAC.load(tmp_path / "again.zip").critic_optimizer.param_groups[0]["lr"] == 1e-5
    with pytest.raises(ValueError, match="critic_learning_rate"):
        PPOKFAC.load(tmp_path / "model.zip", critic_learning_rate=-1.0)


def test_a_model_saved_before_float32_eigh_dim_and_eigh_async_runs_as_it_was_trained(tmp_path, monkeypatch):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, critic_fit="kfac")
    assert model.kfac_optimizer.float32_eigh_dim == 256 and model.critic_optimizer.float32_eigh_dim == 256
    model.learn(64)
    # what sb3_kfac 0.4.0 saved: no such keys, in the settings or in the optimizers' state
    for name in ("kfac_kwargs", "critic_kfac_kwargs"):
        getattr(model, name).pop("float32_eigh_dim")
        getattr(model, name).pop("eigh_async")
    state_dict = KFACOptimizer.state_dict

    def without_the_key(self):
        state = state_dict(self)
        state["kfac"].pop("float32_eigh_dim")
        state["kfac"].pop("pending_decompositions")
        return state

    with monkeypatch.context() as patch:
        patch.setattr(KFACOptimizer, "state_dict", without_the_key)
        model.save(tmp_path / "old.zip")
    old = PPOKFAC.load(tmp_path / "old.zip")
    for optimizer, name in ((old.kfac_optimizer, "kfac_kwargs"), (old.critic_optimizer, "critic_kfac_kwargs")):
        assert optimizer.float32_eigh_dim is None and getattr(old, name)["float32_eigh_dim"] is None
        assert optimizer.eigh_async is False and getattr(old, name)["eigh_async"] is False
        assert all(f.eigh_dtype == torch.float64 for pair in optimizer.factors.values() for f in pair)
    # given to load, a value takes effect in the factors
    wide = PPOKFAC.load(tmp_path / "old.zip", kfac_kwargs=dict(float32_eigh_dim=2))
    assert wide.kfac_kwargs["float32_eigh_dim"] == 2
    assert [f.eigh_dtype for f in wide.kfac_optimizer.factors["mlp_extractor.policy_net.0"]] == [torch.float32] * 2


def _save_without_free_damping(model, path, monkeypatch) -> None:
    """Save ``model`` as a version before ``free_damping`` existed: neither its settings nor its param groups hold it."""
    model.kfac_kwargs.pop("free_damping")
    state_dict = KFACOptimizer.state_dict

    def without_the_key(self):
        state = state_dict(self)
        for group in state["param_groups"]:
            group.pop("free_damping")
        return state

    with monkeypatch.context() as patch:
        patch.setattr(KFACOptimizer, "state_dict", without_the_key)
        model.save(path)


def test_free_damping_is_saved_and_a_model_saved_without_it_runs_as_it_was_trained(tmp_path, monkeypatch):
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, kfac_kwargs=dict(free_damping=0.2))
    model.learn(64)
    model.save(tmp_path / "model.zip")
    loaded = PPOKFAC.load(tmp_path / "model.zip")
    assert loaded.kfac_kwargs["free_damping"] == loaded.kfac_optimizer.param_groups[0]["free_damping"] == 0.2
    _save_without_free_damping(model, tmp_path / "old.zip", monkeypatch)
    old = PPOKFAC.load(tmp_path / "old.zip")
    assert "free_damping" not in old.kfac_optimizer.param_groups[0]  # its blocks are all damped by `damping`
    assert old.kfac_kwargs["free_damping"] is None
    given = PPOKFAC.load(tmp_path / "old.zip", env=model.get_env(), kfac_kwargs=dict(free_damping=0.5))
    assert given.kfac_kwargs["free_damping"] == given.kfac_optimizer.param_groups[0]["free_damping"] == 0.5
    given.learn(64)  # and it steps with it


@pytest.mark.parametrize(
    "kwargs, message, saved",
    [
        (dict(kfac_kwargs=dict(max_dense_dim=2)), "invalid kfac_kwargs max_dense_dim=2; allowed: the saved 1024", {}),
        (dict(kfac_kwargs=dict(damping=-1.0)), "invalid damping=-1.0", {}),
        (dict(critic_kfac_kwargs=dict(damping=-1.0)), "invalid damping=-1.0", dict(critic_fit="kfac")),
        (dict(learning_rate=float("inf")), "invalid learning_rate=inf", {}),
        (
            dict(critic_kfac_kwargs=dict(damping=0.3)),
            "invalid critic_kfac_kwargs={'damping': 0.3}; allowed: None unless",
            dict(critic_fit="joint"),
        ),
        (dict(n_epochs=0), "invalid n_epochs=0", {}),
        (dict(batch_size=1), "invalid batch_size=1 with normalize_advantage=True", {}),
    ],
)
@pytest.mark.fault(
    family="saves",
    fault=(
        "`load()` given a setting that shapes the saved state (`max_dense_dim`) or a bad value (`n_epochs=0`,"
        " `batch_size=1`, an infinite learning rate)"
    ),
    outcome="`ValueError` naming it",
)
def test_load_checks_what_it_is_given(kwargs, message, saved, tmp_path):
    PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, **saved).save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match=re.escape(message)):
        PPOKFAC.load(tmp_path / "model.zip", **kwargs)


@pytest.mark.fault(
    family="saves",
    fault="a save killed midway",
    outcome="the previous file stays whole; no temporary file is left",
)
def test_a_save_that_dies_midway_leaves_the_previous_file_whole(tmp_path, monkeypatch):
    import stable_baselines3.common.base_class as base_class

    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0)
    model.save(tmp_path / "model")  # SB3's naming: .zip added
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]
    good = (tmp_path / "model.zip").read_bytes()

    def dies_midway(path, *args, **kwargs):
        with open(path, "wb") as file:
            file.write(good[: len(good) // 2])
        raise KeyboardInterrupt  # as a kill during the write

    monkeypatch.setattr(base_class, "save_to_zip_file", dies_midway)
    model.learn(64)
    with pytest.raises(KeyboardInterrupt):
        model.save(tmp_path / "model.zip")
    assert (tmp_path / "model.zip").read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]  # no temporary file left behind
    monkeypatch.undo()
    PPOKFAC.load(tmp_path / "model.zip")


def test_a_save_through_a_symbolic_link_writes_its_target_and_keeps_its_permissions(tmp_path):
    import os
    import stat

    from stable_baselines3 import PPO

    for algo, kwargs in ((PPO, dict(batch_size=64)), (PPOKFAC, {})):  # SB3 first: the behaviour to match
        folder = tmp_path / algo.__name__
        folder.mkdir()
        model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **kwargs)
        model.save(folder / "real.zip")
        os.chmod(folder / "real.zip", 0o600)
        (folder / "link.zip").symlink_to("real.zip")
        model.learn(64)
        model.save(folder / "link.zip")
        assert (folder / "link.zip").is_symlink() and os.readlink(folder / "link.zip") == "real.zip"
        assert stat.S_IMODE((folder / "real.zip").stat().st_mode) == 0o600
        assert sorted(p.name for p in folder.iterdir()) == ["link.zip", "real.zip"]
        assert_same_tensors(algo.load(folder / "real.zip").policy.state_dict(), model.policy.state_dict())


@pytest.mark.parametrize("kept", [0.5, 0.99])
@pytest.mark.fault(
    family="saves",
    fault="loading a truncated zip",
    outcome='`ValueError`: not a whole zip file (SB3 alone says "No data found in the saved file")',
)
def test_a_truncated_zip_is_named_as_such(kept, tmp_path):
    PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64).save(tmp_path / "model.zip")
    whole = (tmp_path / "model.zip").read_bytes()
    (tmp_path / "model.zip").write_bytes(whole[: int(len(whole) * kept)])
    with pytest.raises(ValueError, match="model.zip is not a whole zip file"):
        PPOKFAC.load(tmp_path / "model")  # SB3's naming: .zip added


def test_eigh_async_given_to_a_loaded_data_parallel_model_needs_every_process_to_decompose(tmp_path):
    """load(..., kfac_kwargs=dict(eigh_async=True)) on a model whose optimizer assigns factors to processes is
    refused before any setting is written (a stand-in for the DataParallel of a torchrun process)."""
    from types import SimpleNamespace

    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0)
    model.kfac_optimizer.distributed = SimpleNamespace(decompose_mode="assigned")
    damping = model.kfac_optimizer.param_groups[0]["damping"]
    with pytest.raises(ValueError, match="PPOKFAC: KFACOptimizer: invalid eigh_async=True with DataParallel"):
        model._apply_loaded_settings({"kfac_kwargs": {"eigh_async": True, "damping": 0.5}})
    assert model.kfac_optimizer.eigh_async is False and model.kfac_optimizer.param_groups[0]["damping"] == damping


def test_an_acktr_saved_with_log_std_stepped_by_its_damping_keeps_it(tmp_path):
    """ACKTR's default was free_curvature="damping" in 0.3.0-0.4.0: their zips hold it, and it is what they run."""
    model = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, kfac_kwargs=dict(free_curvature="damping"))
    model.learn(64)
    model.save(tmp_path / "acktr.zip")
    loaded = ACKTR.load(tmp_path / "acktr.zip")
    assert loaded.kfac_kwargs["free_curvature"] == loaded.kfac_optimizer.free_curvature == "damping"
    assert loaded.kfac_optimizer.param_groups[0]["free_damping"] is None  # the damping itself, as then


def test_an_acktr_saved_with_the_k_fac_critic_and_log_std_by_its_exact_block_keeps_them(tmp_path):
    """ACKTR's defaults in 0.5.0-0.7.x: the critic fitted by its own K-FAC, log_std by its exact block. Their zips
    hold both (``"auto"`` is saved as what it chose), and that is what they run; 0.8.0's defaults are Adam's critic
    and log_std over its own damping 0.2."""
    model = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, critic_fit="kfac", kfac_kwargs=dict(free_curvature="exact"))
    model.learn(64)
    model.save(tmp_path / "acktr.zip")
    loaded = ACKTR.load(tmp_path / "acktr.zip", env=model.get_env())
    assert loaded.critic_fit == "kfac" and isinstance(loaded.critic_optimizer, KFACOptimizer)
    assert loaded.kfac_kwargs["free_curvature"] == loaded.kfac_optimizer.free_curvature == "exact"
    for a, b in zip(
        model.critic_optimizer.state_dict()["state"].values(), loaded.critic_optimizer.state_dict()["state"].values()
    ):
        for key in a:
            if isinstance(a[key], torch.Tensor):
                torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)
    loaded.learn(64)  # and trains on with them
    new = ACKTR("MlpPolicy", "Pendulum-v1", n_steps=64)
    assert new.critic_fit == "adam" and isinstance(new.critic_optimizer, torch.optim.Adam)
    assert (new.kfac_optimizer.free_curvature, new.kfac_optimizer.param_groups[0]["free_damping"]) == ("damping", 0.2)


def test_a_ppokfac_saved_with_log_std_by_its_exact_block_keeps_it(tmp_path, monkeypatch):
    """PPOKFAC's default was the exact block in 0.4.0-0.5.x: their zips hold free_curvature "exact" and no
    free_damping, and that is what they run; 0.6.0's default steps MlpPolicy's log_std over its own damping 0.2."""
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, kfac_kwargs=dict(free_curvature="exact"))
    model.learn(64)
    _save_without_free_damping(model, tmp_path / "ppokfac.zip", monkeypatch)  # as a zip of 0.4.0-0.5.x
    loaded = PPOKFAC.load(tmp_path / "ppokfac.zip")
    assert loaded.kfac_kwargs["free_curvature"] == loaded.kfac_optimizer.free_curvature == "exact"
    assert loaded.kfac_kwargs["free_damping"] is None and "free_damping" not in loaded.kfac_optimizer.param_groups[0]
    for a, b in zip(model.policy.parameters(), loaded.policy.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    new = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64).kfac_optimizer
    assert (new.free_curvature, new.param_groups[0]["free_damping"]) == ("damping", 0.2)


def test_a_model_saved_with_a_trust_region_of_its_own_keeps_it_and_given_others_says_so(tmp_path):
    """A zip holds δ and kl_clip, so it runs with them whatever the defaults of the version that loads it."""
    own = dict(adaptive_lr_kwargs=dict(delta=0.05), kfac_kwargs=dict(kl_clip=0.05))
    model = PPOKFAC("MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, **own)
    model.learn(64)
    model.save(tmp_path / "ppokfac.zip")
    loaded = PPOKFAC.load(tmp_path / "ppokfac.zip")
    assert loaded.adaptive_lr_kwargs["delta"] == 0.05
    assert loaded.kfac_kwargs["kl_clip"] == loaded.kfac_optimizer.param_groups[0]["kl_clip"] == 0.05
    for algo in (PPOKFAC, ACKTR):  # the defaults: each algorithm's trust region, 0.01 for both
        fresh = algo("MlpPolicy", "Pendulum-v1", n_steps=64)
        assert fresh.adaptive_lr_kwargs["delta"] == fresh.kfac_optimizer.param_groups[0]["kl_clip"] == 0.01
    # other values given to load (rl-zoo3's -i passes the whole YAML entry): they apply, and a warning names them
    with pytest.warns(UserWarning, match=r"kfac_kwargs given here replace the saved ones: kl_clip 0.01 \(saved: 0.05\)"):
        moved = PPOKFAC.load(tmp_path / "ppokfac.zip", kfac_kwargs=dict(kl_clip=0.01), adaptive_lr_kwargs=dict(delta=0.01))
    assert moved.kfac_optimizer.param_groups[0]["kl_clip"] == moved.adaptive_lr_kwargs["delta"] == 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the saved values given again: nothing to say
        PPOKFAC.load(tmp_path / "ppokfac.zip", kfac_kwargs=dict(kl_clip=0.05), adaptive_lr_kwargs=dict(delta=0.05))


def test_a_scheduled_trust_region_is_saved_with_the_model_and_given_again_says_nothing(tmp_path):
    model = PPOKFAC(
        "MlpPolicy", "Pendulum-v1", n_steps=64, seed=0, adaptive_lr_kwargs=dict(delta=LinearSchedule(0.02, 0.0, 1.0))
    )
    model.learn(128)
    model.save(tmp_path / "annealed.zip")
    loaded = PPOKFAC.load(tmp_path / "annealed.zip")
    delta = loaded.adaptive_lr_kwargs["delta"]
    assert isinstance(delta, LinearSchedule) and (delta.start, delta.end, delta.end_fraction) == (0.02, 0.0, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # rl-zoo3's -i gives the entry's schedule again: the same one, however spelt
        PPOKFAC.load(tmp_path / "annealed.zip", adaptive_lr_kwargs=dict(delta=LinearSchedule(0.02, 0, 1)))
    with pytest.warns(UserWarning, match=r"adaptive_lr_kwargs given here replace the saved ones: delta 0.01"):
        PPOKFAC.load(tmp_path / "annealed.zip", adaptive_lr_kwargs=dict(delta=0.01))
