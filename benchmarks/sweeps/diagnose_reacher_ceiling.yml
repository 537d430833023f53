# A diagnosis, not a result (two seeds, 400k steps, Reacher-v5): every K-FAC setting of the ablation ends its 1M steps
# between -5.0 and -6.7 on Reacher (mean over 900k-1M, 0.6.0's defaults -5.17), PPOSGD at -4.13, and the gap opens after
# 200k steps, where the policy's std is already below 0.06 and the exploration noise's control cost is negligible:
# the mean policy stops short. Which of what PPOKFAC does differently from PPOSGD on Reacher stops it, one change at a
# time over 0.6.0's defaults, against the first 400k steps of the defaults' and PPOSGD's 1M-step runs (seeds 0-1):
# the critic (Adam minibatch epochs, as PPOSGD fits it), more K-FAC steps per batch (10 epochs of the whole batch;
# 4 minibatches of 512 per epoch), and the actor's weight decay (3e-4 on the gradient; 0 here). Adam's critic, fitted
# as PPOSGD fits its own (10 epochs of 64 at 3e-4: 320 steps per batch), costs about ten K-FAC critics' time in train();
# group reacher_critic also runs two Adam critics at a fraction of that (40 and 20 steps of 512, lr 2e-3 and 3e-3): on
# the rollouts of a 300k-step run of 0.6.0's defaults (seed 0), a fresh critic fitted each way along them explained
# 0.979 and 0.973 of the variance of each new batch's targets (median over the last two thirds), the 0.6.0 critic 0.954
# and Adam's 10 x 64 0.983, each new batch's targets from the critic's own values (GAE; benchmarks/critic_fit.py,
# benchmarks/results/critic_fit/reacher_s0.md).
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_reacher_ceiling.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.6.0's defaults, whatever the package's defaults are now
0_6_defaults: &defaults_0_6
  critic_fit: kfac
  critic_kfac_kwargs: {weight_decay_mode: damping}
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  reacher_critic:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_6}
    envs: [Reacher-v5]
    seeds: [0, 1]
    n_timesteps: 400000
    variants:
      adam_critic: {critic_fit: adam, n_critic_epochs: 10, critic_kfac_kwargs: null}
      adam_critic_10x512_lr_2e-3:
        {critic_fit: adam, n_critic_epochs: 10, critic_batch_size: 512, critic_learning_rate: 0.002, critic_kfac_kwargs: null}
      adam_critic_5x512_lr_3e-3:
        {critic_fit: adam, n_critic_epochs: 5, critic_batch_size: 512, critic_learning_rate: 0.003, critic_kfac_kwargs: null}
  reacher_ceiling:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_6}
    envs: [Reacher-v5]
    seeds: [0, 1]
    n_timesteps: 400000
    variants:
      n_epochs_10: {n_epochs: 10}
      batch_512: {batch_size: 512}
      weight_decay_0: {kfac_kwargs: {weight_decay: 0.0}}
