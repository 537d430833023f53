# PPOKFAC: PPO's clipped objective optimized with K-FAC (sb3_kfac.PPOKFAC), in rl-zoo3's format.
#
# MuJoCo: the settings of Song & Wu's report (Experiments): (64, 64) tanh networks for actor and critic
# ((256, 256) on Humanoid), batches of 2048 steps, 2 epochs, each K-FAC step on the whole batch, initial
# learning rate 0.03 adapted by the KL rule; with PPOKFAC's defaults where the ablation (docs/ablation.md) chose
# them over the report's: the critic fitted apart by Adam (5 epochs of 512 at 3e-3 per batch) and delta 0.01 (the
# report's: 0.002; kfac_kwargs' kl_clip 0.01, the report's code's); log_std stepped by its gradient over a damping of
# its own, 0.2 (the report describes its exact Fisher block; its code steps it over the damping 0.01); GAE's λ 0.97
# (the report's code's; sb3_kfac 0.2.0-0.7.x and SB3's PPO: 0.95). The report's exact settings (sb3_kfac 0.2.0's): add
#   -params gae_lambda:0.95 critic_fit:"'joint'" adaptive_lr_kwargs:"dict(delta=0.002)" kfac_kwargs:"dict(free_curvature='exact', kl_clip=0.01)"
# K-FAC itself (kfac_kwargs) otherwise keeps the report's code's settings (momentum 0.9, stat_decay 0.99, damping
# 1e-2, weight_decay 3e-4, eigenbases every 2 steps). Observations and rewards are normalized (VecNormalize). The
# -v4 and -v5 ids share one entry through YAML anchors.

HalfCheetah-v5: &mujoco-defaults
  normalize: true
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 2048
  batch_size: null  # the whole batch per K-FAC step
  n_epochs: 2
  gamma: 0.99
  gae_lambda: 0.97
  clip_range: 0.2
  ent_coef: 0.0
  learning_rate: 0.03  # the initial value; adapted from the KL after each update
  adaptive_lr_kwargs:
    delta: 0.01
HalfCheetah-v4: *mujoco-defaults
Hopper-v5: *mujoco-defaults
Hopper-v4: *mujoco-defaults
Walker2d-v5: *mujoco-defaults
Walker2d-v4: *mujoco-defaults
Reacher-v5: *mujoco-defaults
Reacher-v4: *mujoco-defaults
Swimmer-v5: *mujoco-defaults
Swimmer-v4: *mujoco-defaults
InvertedPendulum-v5: *mujoco-defaults
InvertedPendulum-v4: *mujoco-defaults
InvertedDoublePendulum-v5: *mujoco-defaults
InvertedDoublePendulum-v4: *mujoco-defaults
Ant-v5: *mujoco-defaults
Ant-v4: *mujoco-defaults

# the report trains Humanoid for 10M steps with (256, 256) networks
Humanoid-v5: &humanoid
  <<: *mujoco-defaults
  n_timesteps: !!float 1e7
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
Humanoid-v4: *humanoid

# Classic control: settings checked here (docs/zoo.md gives the runs), not the report's; the critic, delta,
# log_std and GAE's λ as those runs had them (sb3_kfac 0.2.0's defaults), until they are measured with the new ones.
CartPole-v1:
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e5
  n_steps: 1024
  batch_size: null
  n_epochs: 2
  gae_lambda: 0.95
  learning_rate: 0.03
  adaptive_lr_kwargs:
    delta: 0.002
  critic_fit: joint
  kfac_kwargs:
    free_curvature: exact
    kl_clip: 0.01

# Pendulum: the critic needs more than 2 steps per batch (2 epochs: -1134 over 3 seeds; 10: about -217)
Pendulum-v1:
  normalize: true
  n_envs: 4
  policy: 'MlpPolicy'
  n_timesteps: !!float 2e5
  n_steps: 512
  batch_size: null
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: 0.03
  adaptive_lr_kwargs:
    delta: 0.002
  critic_fit: joint
  kfac_kwargs:
    free_curvature: exact
    kl_clip: 0.01

# Atari (any NoFrameskip-v4 or ALE/...-v5 id): a starting point taken from baselines' ACKTR Atari settings
# (16 envs, K-FAC's KL clip 1e-3, eigenbases every step, learning rate 0.25 decayed linearly), with PPO's
# 2 epochs and clip range 0.1 on batches of 16 x 32 steps. Not tuned or measured here: this machine has no
# GPU and 10M Atari frames do not fit its budget.
atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'CnnPolicy'
  n_envs: 16
  n_timesteps: !!float 1e7
  n_steps: 32
  batch_size: null
  n_epochs: 2
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  learning_rate: lin_0.25
  adaptive_lr: false
  kfac_kwargs:
    kl_clip: 0.001
    inv_update_freq: 1
    weight_decay: 0.0
