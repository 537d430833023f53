# The report's batch-size question at scale (docs/distributed.md): an update from 2 ranks x 2048 steps (4096
# samples: `world_size: 2`, each rank collecting the entry's n_steps) against one rank's 2048, for K-FAC
# (PPOKFAC at 0.7.0's defaults: the critic by Adam in 5 epochs of 512 per rank, whose gradients are averaged over the
# ranks) and for Adam (PPOSGD, whose minibatch gradients are averaged over the ranks: 2 x 64 per step), on the
# report's batch-size environments. Two budgets: at equal steps (1M steps in all, half the updates of one rank) and
# at equal updates (2M steps in all, the 489 updates of a 1M-step run on one rank). The 1-rank runs: PPOKFAC's of
# benchmarks/sweeps/ablation.yml (group final_adam_critic, `adam_critic_5x512+delta_0.01+free_damping_0.2`),
# PPOSGD's of benchmarks/sweeps/report.yml, seeds 0-4.
#
# Cost on the 2-core development machine: a 2-rank run takes both cores, about 7 min (PPOKFAC) and 9 min (PPOSGD)
# per 1M steps in all (estimates): 2 envs x 3 seeds x 3M steps, about 4.8 hours one run after another.
#
#   python benchmarks/sweep.py benchmarks/sweeps/distributed.yml --jobs 2    # resumable
defaults_0_7: &defaults_0_7
  critic_fit: adam
  n_critic_epochs: 5
  critic_batch_size: 512
  critic_learning_rate: 0.003
  adaptive_lr_kwargs: {delta: 0.01}
  kfac_kwargs: {free_curvature: damping, kl_clip: 0.01, free_damping: 0.2}
  gae_lambda: 0.95
groups:
  equal_steps_ppokfac:
    algos: [ppokfac]
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    world_size: 2
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2: *defaults_0_7
  equal_steps_pposgd:
    algos: [pposgd]
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    world_size: 2
  equal_updates_ppokfac:
    algos: [ppokfac]
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 2000000
    world_size: 2
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2: *defaults_0_7
  equal_updates_pposgd:
    algos: [pposgd]
    envs: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 2000000
    world_size: 2
