"""ACKTR is PPOKFAC with one epoch: one code path, the same parameters after an update."""

import pytest
import torch

from sb3_kfac import ACKTR, PPOKFAC, report_settings


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "CartPole-v1"])
@pytest.mark.parametrize("preset", ["critic apart", "report"])
def test_acktr_equals_ppokfac_with_one_epoch(env_id, preset):
    # log_std by its exact block in both presets: stepped by its gradient over the damping 0.01 it moves 100x its
    # gradient, and the ratio's rounding (below) with it, beyond any float32 tolerance after 3 updates
    kfac_kwargs = dict(inv_update_freq=1, free_curvature="exact")
    # GAE's λ given: PPOKFAC's default is 0.97, ACKTR's 0.95
    settings = dict(n_steps=256, seed=3, kfac_kwargs=kfac_kwargs, gae_lambda=0.95)
    if preset == "report":
        settings = {**report_settings(), **settings}
    else:  # the critic apart by K-FAC in both, given: the defaults' Adam critic shuffles its minibatches
        settings["critic_fit"] = "kfac"
    # 3 updates: the second and third start from adapted learning rates and running-average factors. Each model
    # is built (which seeds the global random generators) and trained before the next one is built.
    acktr = ACKTR("MlpPolicy", env_id, **settings)
    initial = {name: p.detach().clone() for name, p in acktr.policy.named_parameters()}
    acktr.learn(3 * 256)
    ppokfac = PPOKFAC("MlpPolicy", env_id, n_epochs=1, **settings)
    for name, p in ppokfac.policy.named_parameters():
        torch.testing.assert_close(p, initial[name], rtol=0, atol=0)  # the same start
    ppokfac.learn(3 * 256)

    assert acktr.critic_fit == ppokfac.critic_fit == ("joint" if preset == "report" else "kfac")
    assert acktr.policy.optimizer.steps == ppokfac.policy.optimizer.steps == 3
    assert acktr.policy.optimizer.param_groups[0]["lr"] == pytest.approx(ppokfac.policy.optimizer.param_groups[0]["lr"])
    assert acktr.policy.optimizer.param_groups[0]["lr"] != 0.03  # the rule did act
    moved = False
    for (name, a), b in zip(acktr.policy.named_parameters(), ppokfac.policy.parameters()):
        # PPO's ratio is exp(log π - log π_old) = 1 up to rounding: its gradient matches A2C's to float precision
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6, msg=lambda m, name=name: f"{name}: {m}")
        moved = moved or not torch.equal(a, initial[name])
    assert moved
