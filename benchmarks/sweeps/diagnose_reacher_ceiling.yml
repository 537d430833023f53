# A diagnosis, not a result (two seeds, 400k steps, Reacher-v5): every K-FAC setting of the ablation ends its 1M steps
# between -5.0 and -6.7 on Reacher (mean over 900k-1M, 0.6.0's defaults -5.17), PPOSGD at -4.13, and the gap opens after
# 200k steps, where the policy's std is already below 0.06 and the exploration noise's control cost is negligible:
# the mean policy stops short. Which of what PPOKFAC does differently from PPOSGD on Reacher stops it, one change at a
# time over 0.6.0's defaults, against the first 400k steps of the defaults' and PPOSGD's 1M-step runs (seeds 0-1):
# the critic (Adam minibatch epochs, as PPOSGD fits it), more K-FAC steps per batch (10 epochs of the whole batch;
# 4 minibatches of 512 per epoch), and the actor's weight decay (3e-4 on the gradient; 0 here).
#
#   python benchmarks/sweep.py benchmarks/sweeps/diagnose_reacher_ceiling.yml --results benchmarks/results/diagnostics

# PPOKFAC as these runs ran it, sb3_kfac 0.6.0's defaults, whatever the package's defaults are now
0_6_defaults: &defaults_0_6
  critic_fit: kfac
  critic_kfac_kwargs: {weight_decay_mode: damping}
  n_critic_epochs: 5
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.01}
groups:
  reacher_ceiling:
    algos: [ppokfac]
    base: {ppokfac: *defaults_0_6}
    envs: [Reacher-v5]
    seeds: [0, 1]
    n_timesteps: 400000
    variants:
      adam_critic: {critic_fit: adam, n_critic_epochs: 10, critic_kfac_kwargs: null}
      n_epochs_10: {n_epochs: 10}
      batch_512: {batch_size: 512}
      weight_decay_0: {kfac_kwargs: {weight_decay: 0.0}}
