# A diagnosis, not a result (one seed, 100k steps): how each update's KL divides between the policy's mean and its
# std (the curves' `kl` and `kl_std` columns) on Reacher-v5, whose early return is mostly the control cost of
# exploration (Σ a² per step, actions clipped to [-1, 1]), so that the std's fall sets the early curve. PPOSGD,
# PPOKFAC's defaults (0.4.0's), and the same with the actor's K-FAC damping raised from 0.01 to 0.1 and to 1.0,
# which bounds K-FAC's steps along the directions where the Fisher is flat (docs/ablation.md, "The sixth round",
# quotes these runs). The curves are in benchmarks/results/diagnostics/.
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_kl_split.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.4.0's defaults, whatever the package's defaults are now
0_4_defaults: &defaults_0_4
  critic_fit: kfac
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: exact, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  kl_split:
    algos: [ppokfac, pposgd]
    base: {ppokfac: *defaults_0_4}
    envs: [Reacher-v5]
    seeds: [0]
    n_timesteps: 100000
  kl_split_damping:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Reacher-v5]
    seeds: [0]
    n_timesteps: 100000
    variants:
      damping_0.1: {kfac_kwargs: {damping: 0.1}}
      damping_1: {kfac_kwargs: {damping: 1.0}}
