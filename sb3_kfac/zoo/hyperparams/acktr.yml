# ACKTR: A2C's objective, one K-FAC step per batch (sb3_kfac.ACKTR), in rl-zoo3's format.
#
# MuJoCo: the report's ACKTR (its PPOKFAC with one epoch): (64, 64) tanh networks for actor and critic
# ((256, 256) on Humanoid), batches of 2048 steps, normalized advantages, initial learning rate 0.03
# adapted by the KL rule, K-FAC at ACKTR's defaults: those of the report's code, with the critic fitted apart by
# Adam (5 epochs of 512 at 3e-3 per batch), delta 0.01 (the report's: 0.002) and log_std stepped by its gradient over
# a damping of its own, 0.2 (docs/ablation.md). The report's exact settings: add
#   -params critic_fit:"'joint'" adaptive_lr_kwargs:"dict(delta=0.002)" kfac_kwargs:"dict(free_curvature='exact', kl_clip=0.01)"
# Observations and rewards are normalized (VecNormalize). -v4 and -v5 share one entry through anchors.

HalfCheetah-v5: &mujoco-defaults
  normalize: true
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 2048
  gamma: 0.99
  gae_lambda: 0.95
  normalize_advantage: true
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

Humanoid-v5: &humanoid
  <<: *mujoco-defaults
  n_timesteps: !!float 1e7
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
Humanoid-v4: *humanoid

# Classic control: settings checked here (docs/zoo.md gives the runs), not the report's; the critic, delta and
# log_std as those runs had them (sb3_kfac 0.2.0's defaults), until they are measured with the new ones.
CartPole-v1:
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e5
  n_steps: 1024
  learning_rate: 0.03
  adaptive_lr_kwargs:
    delta: 0.002
  critic_fit: joint
  kfac_kwargs:
    free_curvature: exact

# Pendulum: one step per batch needs many small batches (4 x 512 steps: -1296 over 3 seeds after 2e5 steps)
Pendulum-v1:
  normalize: true
  n_envs: 4
  policy: 'MlpPolicy'
  n_timesteps: !!float 4e5
  n_steps: 64
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: 0.03
  adaptive_lr_kwargs:
    delta: 0.002
  critic_fit: joint
  kfac_kwargs:
    free_curvature: exact

# Atari: baselines' ACKTR Atari settings (16 envs x 20 steps, learning rate 0.25 decayed linearly, K-FAC's
# KL clip 1e-3, eigenbases every step, entropy 0.01, gradient clipping 0.5). Not tuned or measured here:
# this machine has no GPU and 10M Atari frames do not fit its budget.
atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'CnnPolicy'
  n_envs: 16
  n_timesteps: !!float 1e7
  n_steps: 20
  gamma: 0.99
  gae_lambda: 1.0
  normalize_advantage: false
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  learning_rate: lin_0.25
  adaptive_lr: false
  kfac_kwargs:
    kl_clip: 0.001
    inv_update_freq: 1
    weight_decay: 0.0
