# A diagnosis, not a result (one seed, 150k steps): log_std stepped by its own damping λ_f = 0.2 (`free_curvature:
# damping`, `free_damping: 0.2`: about 10 times as far as its exact block, a twentieth of the ACKTR code's λ = 0.01)
# over PPOKFAC's defaults, on Hopper-v5 and Reacher-v5, against the defaults' and PPOSGD's runs of
# diagnose_critic.yml: how fast the policy's std falls (the curves' `policy_std`) and what the early returns do.
# Under its exact block PPOKFAC's std is 0.97 after 150k steps on Hopper where PPOSGD's is 0.73.
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_log_std_step.yml --results benchmarks/results/diagnostics
groups:
  log_std_step:
    algos: [ppokfac]
    envs: [Hopper-v5, Reacher-v5]
    seeds: [0]
    n_timesteps: 150000
    variants:
      free_damping_0.2: {kfac_kwargs: {free_curvature: damping, free_damping: 0.2}}
