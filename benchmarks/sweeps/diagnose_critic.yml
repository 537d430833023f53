# A diagnosis, not a result (one seed, 150k steps): how well each critic predicts the returns of the batch it has just
# collected (the curves' `explained_variance`) and fits them (`fitted_explained_variance`) on Hopper-v5, where PPOKFAC
# trails PPOSGD early (R@250k 1506 against 1892, 5 seeds each), and on Reacher-v5, where it also ends lower (R@1M −4.9
# against −4.1). PPOSGD; PPOKFAC's 0.4.0 defaults (the critic fitted apart by 5 K-FAC steps per batch at the learning
# rate 0.1); the same with the reference's 25 K-FAC steps, with its 5 steps at the learning rate 0.3, and with the critic
# fitted by Adam as PPOSGD fits its (10 epochs of 64). The curves are in benchmarks/results/diagnostics/.
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_critic.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.4.0's defaults, whatever the package's defaults are now
0_4_defaults: &defaults_0_4
  critic_fit: kfac
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: exact, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  critic:
    algos: [pposgd, ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Hopper-v5]
    seeds: [0]
    n_timesteps: 150000
  critic_fits:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Hopper-v5]
    seeds: [0]
    n_timesteps: 150000
    variants:
      kfac_critic_25: {n_critic_epochs: 25}
      adam_critic: {critic_fit: adam}
      kfac_critic_lr_0.3: {critic_learning_rate: 0.3}
  critic_reacher:
    algos: [pposgd, ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Reacher-v5]
    seeds: [0]
    n_timesteps: 150000
  critic_fits_reacher:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_4}
    envs: [Reacher-v5]
    seeds: [0]
    n_timesteps: 150000
    variants:
      kfac_critic_25: {n_critic_epochs: 25}
      adam_critic: {critic_fit: adam}
      kfac_critic_lr_0.3: {critic_learning_rate: 0.3}
