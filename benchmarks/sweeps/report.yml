# The report's experiments (Song & Wu, Experiments) on gymnasium MuJoCo -v5, in the order they are run.
# The settings are the packaged rl-zoo3 entries (sb3_kfac/zoo/hyperparams/<algo>.yml); a variant overrides
# the keys it names, as `-params` would. A run shared by several groups (same algo, env, variant, seed and
# length) is run once: the epochs and batch-size groups reuse the sample-complexity runs for ACKTR
# (1 epoch) and for PPOKFAC's defaults (2 epochs, 2048 steps).
#
# PPOKFAC and ACKTR run with the report's settings (sb3_kfac 0.2.0's defaults, sb3_kfac.report_settings()): `base`
# gives them to every run of a group, under its variant's own keys.
report: &report
  critic_fit: joint
  adaptive_lr_kwargs: {delta: 0.002}
  kfac_kwargs: {free_curvature: exact, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  # 1. sample complexity: PPOKFAC, PPOSGD and ACKTR, 3 seeds first
  sample_complexity:
    algos: [ppokfac, pposgd, acktr]
    base: {ppokfac: *report, acktr: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5, InvertedDoublePendulum-v5, Swimmer-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
  # 3. epochs: 1 is ACKTR (above), 2 is PPOKFAC's default (above)
  epochs:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      n_epochs_4: {n_epochs: 4}
      n_epochs_8: {n_epochs: 8}
  # 2. batch size: samples per update; 2048 is PPOKFAC's default (above)
  batch_size:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      n_steps_1024: {n_steps: 1024}
      n_steps_4096: {n_steps: 4096}
  # 5. Swimmer with PPOKFAC's learning rate decayed linearly from 0.03 instead of adapted
  swimmer_linear_lr:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Swimmer-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      linear_lr: {adaptive_lr: false, learning_rate: lin_0.03}
  # not in the report: does a wider trust region close the gap to PPOSGD, whose updates move the policy
  # several times δ per batch (docs/results.md, "The step size at work")?
  trust_region_radius:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      delta_0.01: {adaptive_lr_kwargs: {delta: 0.01}}
  # Humanoid, (256, 256): as long as the machine allows (the report: 10M steps)
  humanoid:
    algos: [ppokfac, pposgd]
    base: {ppokfac: *report}
    envs: [Humanoid-v5]
    seeds: [0]
    n_timesteps: 2000000
  # 1. the goal of five seeds
  sample_complexity_seeds_3_4:
    algos: [ppokfac, pposgd, acktr]
    base: {ppokfac: *report, acktr: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5, InvertedDoublePendulum-v5, Swimmer-v5]
    seeds: [3, 4]
    n_timesteps: 1000000
