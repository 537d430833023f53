# A diagnosis, not a result (one seed, 150k steps): log_std stepped by its own damping λ_f = 0.2 (`free_curvature:
# damping`, `free_damping: 0.2`: about 10 times as far as its exact block, a twentieth of the ACKTR code's λ = 0.01)
# over PPOKFAC's 0.4.0 defaults, on Hopper-v5 and Reacher-v5, against the defaults' and PPOSGD's runs of
# diagnose_critic.yml: how fast the policy's std falls (the curves' `policy_std`) and what the early returns do.
# Under its exact block PPOKFAC's std is 0.97 after 150k steps on Hopper where PPOSGD's is 0.73.
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_log_std_step.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.4.0's defaults, whatever the package's defaults are now
0_4_defaults: &defaults_0_4
  critic_fit: kfac
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: exact, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  log_std_step:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Hopper-v5, Reacher-v5]
    seeds: [0]
    n_timesteps: 150000
    variants:
      free_damping_0.2: {kfac_kwargs: {free_curvature: damping, free_damping: 0.2}}
