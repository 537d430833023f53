# PPOSGD: SB3's PPO with the report's first-order settings (sb3_kfac.PPOSGD), in rl-zoo3's format.
#
# MuJoCo: the PPO paper's settings, which the report uses: (64, 64) tanh networks for actor and critic,
# 2048 steps per update, 10 epochs of minibatches of 64, Adam at 3e-4 decayed linearly to 0, clip range
# 0.2, gamma 0.99, GAE lambda 0.95. Humanoid: (256, 256) networks and a learning rate of 1e-4 (decayed),
# as in the report. Observations and rewards are normalized (VecNormalize). -v4 and -v5 share one entry.

HalfCheetah-v5: &mujoco-defaults
  normalize: true
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  learning_rate: lin_3e-4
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
  learning_rate: lin_1e-4
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
Humanoid-v4: *humanoid

# Classic control: the report's settings on smaller batches (docs/zoo.md gives the runs).
CartPole-v1:
  n_envs: 1
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e5
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  learning_rate: lin_3e-4

Pendulum-v1:
  normalize: true
  n_envs: 4
  policy: 'MlpPolicy'
  n_timesteps: !!float 2e5
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: lin_1e-3

# Atari: the PPO paper's Atari settings (8 envs x 128 steps, 4 epochs of 256, Adam 2.5e-4 and clip range
# 0.1, both decayed linearly, entropy 0.01). Not measured here.
atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'CnnPolicy'
  n_envs: 8
  n_timesteps: !!float 1e7
  n_steps: 128
  batch_size: 256
  n_epochs: 4
  clip_range: lin_0.1
  ent_coef: 0.01
  vf_coef: 0.5
  learning_rate: lin_2.5e-4
