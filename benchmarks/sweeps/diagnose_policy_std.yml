# A diagnosis, not a result (one seed, 300k steps): how fast the policy's std falls under the second stage's
# candidate (sb3_kfac 0.3.0's defaults: "default" here, log_std stepped by its gradient over the damping), with
# log_std's exact Fisher block instead, and under PPOSGD. The curves are in benchmarks/results/diagnostics/;
# the PPOKFAC "default" run was stopped at 286k of its 300k steps, so it has no .json.
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_policy_std.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.3.0's defaults (log_std stepped by its gradient over the damping), whatever
# the package's defaults are now
0_3_defaults: &defaults_0_3
  critic_fit: kfac
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: damping, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  diag:
    algos: [ppokfac, pposgd]
    base: {ppokfac: *defaults_0_3}
    envs: [HalfCheetah-v5]
    seeds: [1]
    n_timesteps: 300000
  diag_exact:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_3}
    envs: [HalfCheetah-v5, Reacher-v5]
    seeds: [1]
    n_timesteps: 300000
    variants:
      log_std_exact: {kfac_kwargs: {free_curvature: exact}}
