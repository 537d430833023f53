# The ablation of PPOKFAC's settings (docs/ablation.md): which of the differences between sb3_kfac 0.2.0 and
# the report's code base (openai/baselines old_acktr_cont) closes the gap to PPOSGD. A variant overrides the
# keys of the packaged rl-zoo3 entry that it names, as `-params` would.
#
# The screen: 500k steps x 3 seeds on Reacher, Hopper and HalfCheetah, most promising first. Its baselines
# are the first 500k steps of the 1M-step runs of benchmarks/sweeps/report.yml (PPOKFAC's 0.2.0 defaults,
# PPOSGD), and of the 1M-step δ = 0.01 runs on Hopper: a K-FAC run's adapted learning rate does not depend on
# the run's length, so its first 500k steps are those of a 500k-step run. PPOSGD's linear schedule does.
#
# Every variant names all of the settings that PPOKFAC's defaults changed after this ablation (critic_fit, its
# steps, delta, log_std's curvature; GAE's lambda through `base`, which names 0.2.0's 0.95) over `base`, sb3_kfac 0.2.0's (the report's), so that a variant means the
# same whatever the package's defaults are; a variant's kfac_kwargs go into the base's.
report: &report
  critic_fit: joint
  adaptive_lr_kwargs: {delta: 0.002}
  kfac_kwargs: {free_curvature: exact, kl_clip: 0.01}
  gae_lambda: 0.95
groups:
  # the combination that the issue's two-seed check found level with PPOSGD, with either critic
  screen_combined:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic+delta_0.01+log_std_damping:
        critic_fit: adam
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping}
      kfac_critic+delta_0.01+log_std_damping:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 25
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping}
  # the cost of the critic's fit: 25 K-FAC steps per batch (the reference's) make train() about 0.3 of PPOSGD's,
  # 10 Adam epochs of 64 about 0.6; fewer K-FAC steps, and Adam on larger minibatches, cost less
  screen_critic_steps:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.01+log_std_damping:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping}
      adam_critic_5x256+delta_0.01+log_std_damping:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 256
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping}
  # one change at a time from the 0.2.0 defaults
  screen_single:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic: {critic_fit: adam}
      kfac_critic: {critic_fit: kfac, n_critic_epochs: 25, critic_kfac_kwargs: {weight_decay_mode: damping}}
      log_std_damping: {kfac_kwargs: {free_curvature: damping}}
      momentum_dampened: {kfac_kwargs: {dampening: 0.9}}
      weight_decay_damping: {kfac_kwargs: {weight_decay_mode: damping}}
      gae_lambda_0.97: {gae_lambda: 0.97}
      no_reward_norm: {normalize: "{'norm_obs': True, 'norm_reward': False}"}
      time_feature: {env_wrapper: [sb3_contrib.common.wrappers.TimeFeatureWrapper]}
      previous_obs:
        env_wrapper: [{gymnasium.wrappers.FrameStackObservation: {stack_size: 2, padding_type: zero}}]
  # δ = 0.01 alone: Hopper's runs are the 1M-step ones of report.yml (group trust_region_radius)
  screen_single_delta:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      delta_0.01: {adaptive_lr_kwargs: {delta: 0.01}}
  # the combination built up one step at a time
  screen_cumulative:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic+delta_0.01:
        critic_fit: adam
        adaptive_lr_kwargs: {delta: 0.01}
      kfac_critic+delta_0.01:
        critic_fit: kfac
        n_critic_epochs: 25
        critic_kfac_kwargs: {weight_decay_mode: damping}
        adaptive_lr_kwargs: {delta: 0.01}
  # The second stage: the screen's candidate that keeps train() within 0.15 of PPOSGD's (5 K-FAC critic steps, not
  # the reference's 25, which cost 0.3-0.5), 1M steps x 5 seeds against PPOSGD's 1M-step runs of report.yml.
  final_ppokfac:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants: &candidate
      kfac_critic_5+delta_0.01+log_std_damping:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping}
  final_ppokfac_seeds_3_4:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [3, 4]
    n_timesteps: 1000000
    variants: *candidate
  # the second stage's candidate with log_std's exact Fisher block instead of its damping: at the damping, the
  # policy's std fell to 0.1 by 225k steps on HalfCheetah (PPOSGD's: 0.53) and the runs that stalled did so
  # from there on (benchmarks/sweeps/diagnose_policy_std.yml, one seed, 300k steps)
  final_log_std_exact:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [HalfCheetah-v5, Hopper-v5, Reacher-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants: &candidate_exact
      kfac_critic_5+delta_0.01:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
  final_log_std_exact_seeds_3_4:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [HalfCheetah-v5, Hopper-v5, Reacher-v5]
    seeds: [3, 4]
    n_timesteps: 1000000
    variants: *candidate_exact
  # The third round: changes over 0.4.0's defaults (the second stage's `kfac_critic_5+delta_0.01`), for Reacher's
  # slow start (R@250k -10.4 against PPOSGD's -5.3: its return is mostly the control cost, and the std falls
  # more slowly than PPOSGD's) and Hopper's gap (R@250k 1506 against 1892). Each update's KL is held near δ
  # (the trust region's ν is 1 in 99% of updates), about 0.01, while PPOSGD's runs at 0.012-0.026 up to 250k
  # steps on Reacher: a larger δ with the trust region scaled with it, and more epochs at the same δ. Compared
  # with the first 500k steps of the 0.4.0 candidate's runs (docs/ablation.md, "The third round").
  screen_over_0_4:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.02: &delta_0_02
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {kl_clip: 0.02}
      kfac_critic_5+delta_0.01+epochs_4:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        n_epochs: 4
  # The third round's choice at 1M steps x 5 seeds, against PPOSGD and 0.4.0's defaults (the second stage's runs).
  # The rule, fixed before these runs: PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above
  # 0.4.0's defaults' on more of the three environments; otherwise 0.4.0's defaults stay (docs/ablation.md).
  final_over_0_4:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.02: *delta_0_02
  # The fourth round: changes over the third round's choice, tested against its 500k-step runs (every seed they
  # have). The reference's K-FAC (old_acktr_cont's kfac.py) adds the policy's weight decay (3e-4) to the damping of
  # its weight blocks only, with no L2 term in the loss; the actor here adds 3e-4·θ to every gradient as well, which
  # pulls the weights to 0 by about lr·wd/λ per step along the flattest directions of the Fisher. And δ 0.04: from
  # δ 0.01 to 0.02 Reacher's AUC rose from -18.7 to -14.3, and between 200k and 500k steps on Reacher PPOSGD's KL
  # per update has the quartiles 0.022/0.028/0.035 (5 seeds), δ 0.02's 0.014/0.017/0.021 (3 seeds). The rule, fixed before the round's runs: as the third
  # round's, with the third round's choice in place of 0.4.0's defaults.
  screen_over_delta_0_02:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.02+weight_decay_damping:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {kl_clip: 0.02, weight_decay_mode: damping}
      kfac_critic_5+delta_0.04:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.04}
        kfac_kwargs: {kl_clip: 0.04}
  # The fifth round: δ annealed linearly to 0 over the run, as PPOSGD anneals its learning rate (KLAdaptiveLR's
  # delta: lin_<start>), from 0.02 (on average 0.01, 0.4.0's) and from 0.04 (on average 0.02), kl_clip at the start
  # value. An annealed δ depends on the run's length: 1M steps, against 0.4.0's defaults' 1M-step runs. The rule,
  # fixed before the round's runs (docs/ablation.md, "The fifth round"): as the third round's; the change that goes
  # on gets seeds 3 and 4.
  screen_annealed_delta:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_lin_0.02:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: lin_0.02}
        kfac_kwargs: {kl_clip: 0.02}
      kfac_critic_5+delta_lin_0.04:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: lin_0.04}
        kfac_kwargs: {kl_clip: 0.04}
  # The fourth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The fourth round's outcome"), against PPOSGD
  # and 0.4.0's defaults (the second stage's runs). The rule, fixed before these runs, as the third round's 1M stage:
  # PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above 0.4.0's defaults' on more of the
  # three environments; otherwise 0.4.0's defaults stay.
  final_over_delta_0_02:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.02+weight_decay_damping:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {kl_clip: 0.02, weight_decay_mode: damping}
  # The sixth round: the actor's K-FAC damping, 0.01 (the report's code's) raised to 0.1 and to 1.0, over 0.4.0's
  # defaults. Over the first 40 updates on Reacher (one seed each, benchmarks/sweeps/diagnose_kl_split.yml) PPOSGD
  # spends 0.29 of its KL on the std, 0.4.0's defaults 0.04. The hypothesis: K-FAC gives large steps to the directions
  # where the Fisher is flat, where a 2048-sample gradient is least certain, and a larger damping bounds them.
  # Tested against the first 500k steps of 0.4.0's 1M-step runs; the rule, fixed before the round's runs: as the
  # third round's (docs/ablation.md, "The sixth round").
  screen_damping:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.01+damping_0.1:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {damping: 0.1}
      kfac_critic_5+delta_0.01+damping_1:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {damping: 1.0}
  # The seventh round: log_std stepped by its own damping λ_f (`free_curvature: damping`, `free_damping`), 0.2 and 0.5
  # (about 10 and 4 times as far as its exact block, where the report's code's λ = 0.01 steps it about 200 times as
  # far), over 0.4.0's defaults. In one-seed diagnoses at 150k steps (benchmarks/sweeps/diagnose_log_std_step.yml) λ_f
  # 0.2 brought the std's fall near PPOSGD's on Hopper and Reacher. Tested against the first 500k steps of 0.4.0's
  # 1M-step runs; the rule, fixed before the round's runs: as the third round's (docs/ablation.md, "The seventh
  # round").
  screen_log_std_step:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.01+free_damping_0.2:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
      kfac_critic_5+delta_0.01+free_damping_0.5:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.5}
  # The seventh round's choice at 1M steps x 5 seeds (docs/ablation.md, "The seventh round's outcome"), against PPOSGD
  # and 0.4.0's defaults (the second stage's runs). The rule, fixed before these runs, as the third round's 1M stage:
  # PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above 0.4.0's defaults' on more of the
  # three environments; otherwise 0.4.0's defaults stay. Where the candidates of several stages win, the rule between
  # stages decides (docs/ablation.md, "PPOKFAC's default, from the stages"). Hopper first: the round's weakest.
  final_log_std_step:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.01+free_damping_0.2:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
  # The eighth round: two changes over 0.6.0's defaults (log_std stepped by its own damping 0.2), each moving the policy
  # further per sample where the defaults hold each update's KL at delta and trail PPOSGD (docs/ablation.md, "The
  # eighth round"). Tested against the first 500k steps of the seventh round's 1M-step runs; the rule, fixed before
  # the round's runs: as the third round's.
  screen_over_0_6:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.01+free_damping_0.2+n_steps_1024:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
        n_steps: 1024
      kfac_critic_5+delta_0.02+free_damping_0.2:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.02}
  # The ninth round: the critic fitted by Adam in fewer, larger steps than PPOSGD's own (10 x 64 at 3e-4), over 0.6.0's
  # defaults: on Reacher every K-FAC setting stops short of PPOSGD after 200k steps, and Adam's critic did not
  # (benchmarks/sweeps/diagnose_reacher_ceiling.yml; docs/ablation.md, "The ninth round"). Tested against the first 500k
  # steps of the seventh round's 1M-step runs; the rule, fixed before the round's runs: as the third round's, among the
  # changes whose train() stays within 0.15 of PPOSGD's (benchmarks/bench_train_time.py, nothing else running).
  screen_adam_critic:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic_10x512+delta_0.01+free_damping_0.2:
        critic_fit: adam
        n_critic_epochs: 10
        critic_batch_size: 512
        critic_learning_rate: 0.002
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
      adam_critic_5x512+delta_0.01+free_damping_0.2:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
  # The eighth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The eighth round's outcome"), against PPOSGD
  # (the second stage's runs) and 0.6.0's defaults (the seventh round's stage). The rule, fixed before the round's
  # runs, as the third round's 1M stage: PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above
  # 0.6.0's defaults' on more of the three environments; where several stages over 0.6.0 win, the rule between them
  # decides (docs/ablation.md, "PPOKFAC's default over 0.6.0's, from the stages"). Reacher first: the round's weakest.
  final_over_0_6:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.02+free_damping_0.2:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.02}
  # The tenth round: the eighth round's choice (delta 0.02 with kl_clip 0.02) and the ninth's (the critic fitted by Adam in
  # 5 epochs of 512 at 3e-3) together, over 0.6.0's defaults: each led where the other led least (docs/ablation.md,
  # "The tenth round"). Tested against the first 500k steps of the seventh round's 1M-step runs; the rule, fixed before
  # the round's runs: it goes on to a 1M-step stage if its train() stays within 0.15 of PPOSGD's and its mean
  # ΔAUC/|PPOSGD's AUC| is above 0 and above each of the two choices' own; otherwise their stages decide.
  screen_combined_0_6:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic_5x512+delta_0.02+free_damping_0.2:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.02}
  # The eleventh round: the eighth round's choice (delta 0.02 with kl_clip 0.02) with the ACKTR code's momentum convention
  # (dampening 0.9: a steady-state step of eta*nu*V, the step kl_clip bounds, instead of heavy-ball's eta*nu*V/(1-m)), over
  # 0.6.0's defaults (docs/ablation.md, "The eleventh round"). Tested against the first 500k steps of the seventh round's
  # 1M-step runs; the rule, fixed before the round's runs, in benchmarks/ablation_rounds.py.
  screen_dampening_0_6:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Reacher-v5, Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      kfac_critic_5+delta_0.02+free_damping_0.2+dampening_0.9:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.02, dampening: 0.9}
  # The twelfth round: GAE's lambda 0.97, the ACKTR code's, over 0.7.0's defaults (the ninth round's choice; docs/ablation.md,
  # "The twelfth round"). Tested against the first 500k steps of the ninth round's 1M-step runs; the rule, fixed before the
  # round's runs, in benchmarks/ablation_rounds.py. Hopper first: the environment the change is for.
  screen_gae_lambda_0_7:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, Reacher-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 500000
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2+gae_lambda_0.97:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
        gae_lambda: 0.97
  # The twelfth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The twelfth round's outcome"), against PPOSGD
  # (the second stage's runs) and 0.7.0's defaults (the ninth round's stage). The rule, fixed before the round's runs,
  # as the third round's 1M stage; where several stages over 0.7.0 win, the rule between them decides. Hopper first:
  # the environment the round was for.
  final_gae_lambda_0_7:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2+gae_lambda_0.97:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
        gae_lambda: 0.97
  # The thirteenth round: delta annealed linearly from 0.02 to 0 over the run, kl_clip staying at 0.01, over 0.8.0's
  # defaults (the twelfth round's choice; docs/ablation.md, "The thirteenth round"). An annealed delta depends on the run's
  # length: tested at 1M steps against the twelfth round's stage; the rule, fixed before the round's runs, in
  # benchmarks/ablation_rounds.py. Hopper first: the environment it trails most on.
  screen_annealed_delta_0_8:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, Reacher-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      adam_critic_5x512+delta_lin_0.02+free_damping_0.2+gae_lambda_0.97:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: lin_0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.01}
        gae_lambda: 0.97
  # The thirteenth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The thirteenth round's outcome"): the round
  # ran at 1M steps, so its seeds 0-2 are this stage's and seeds 3 and 4 are added. Against PPOSGD (the second stage's
  # runs) and 0.8.0's defaults (the twelfth round's stage). The rule, fixed before the round's runs, as the third
  # round's 1M stage; where several stages over 0.8.0 win, the rule between them decides.
  final_annealed_delta_0_8:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, Reacher-v5, HalfCheetah-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      adam_critic_5x512+delta_lin_0.02+free_damping_0.2+gae_lambda_0.97:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: lin_0.02}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, kl_clip: 0.01}
        gae_lambda: 0.97
  # The ninth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The ninth round's outcome"), against PPOSGD
  # (the second stage's runs) and 0.6.0's defaults (the seventh round's stage). The rule, fixed before the round's
  # runs, as the third round's 1M stage; where several stages over 0.6.0 win, the rule between them decides.
  final_adam_critic:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
  # The sixth round's choice at 1M steps x 5 seeds (docs/ablation.md, "The sixth round's outcome"), against PPOSGD and
  # 0.4.0's defaults (the second stage's runs). The rule, fixed before these runs, as the third round's 1M stage:
  # PPOKFAC's default becomes the candidate if its mean AUC over 1M steps is above 0.4.0's defaults' on more of the
  # three environments; otherwise 0.4.0's defaults stay. Hopper first: the screen's one environment against it.
  final_damping:
    algos: [ppokfac]
    base: {ppokfac: *report}
    envs: [Hopper-v5, HalfCheetah-v5, Reacher-v5]
    seeds: [0, 1, 2, 3, 4]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.01+damping_1:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {damping: 1.0}
  # PPOSGD's Reacher seeds 3-4 (report.yml's group sample_complexity_seeds_3_4 names the same runs)
  final_pposgd_reacher_seeds_3_4:
    algos: [pposgd]
    envs: [Reacher-v5]
    seeds: [3, 4]
    n_timesteps: 1000000
  # ACKTR with the same changes, against the published ACKTR figures at 1M steps
  final_acktr:
    algos: [acktr]
    envs: [Hopper-v5, Reacher-v5, InvertedDoublePendulum-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants: *candidate
  # ACKTR with log_std by its exact block, PPOKFAC's choice at 1M steps. Stepped by its damping (final_acktr), ACKTR's
  # std fell to 0.03 within 220k steps on Reacher and to 0.04-0.08 within 100k on InvertedDoublePendulum, whose
  # runs then ended at 189, 2041 and 5824 (R@1M; 0.2.0's defaults: 8361, 8212, 8356). The rule between the two settings,
  # written down before these runs: ACKTR's default becomes the one whose mean AUC over 1M steps is higher on more
  # of the three environments (docs/ablation.md, "ACKTR against the published ACKTR").
  final_acktr_log_std_exact:
    algos: [acktr]
    base: {acktr: *report}
    envs: [InvertedDoublePendulum-v5, Reacher-v5, Hopper-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants: *candidate_exact
  # ACKTR with log_std stepped by its own damping λ_f = 0.2 (`free_curvature: damping`, `free_damping: 0.2`: about 10
  # times as far as its exact block, a twentieth of the report's code's step), the seventh round's first change: ACKTR
  # takes one step per batch, so under its exact block its std falls more slowly still than PPOKFAC's, and stepped by
  # the damping alone (λ = 0.01) it collapsed on InvertedDoublePendulum (final_acktr). Against ACKTR's defaults
  # (final_acktr_log_std_exact's runs). ACKTR is judged at 1M steps, so its screen runs there. The rule, written down
  # before these runs: ACKTR's default becomes λ_f = 0.2 if its mean AUC over 1M steps is higher on more of the three
  # environments (docs/ablation.md, "ACKTR against the published ACKTR").
  screen_acktr_log_std_step:
    algos: [acktr]
    base: {acktr: *report}
    envs: [Reacher-v5, InvertedDoublePendulum-v5, Hopper-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      kfac_critic_5+delta_0.01+free_damping_0.2:
        critic_fit: kfac
        critic_kfac_kwargs: {weight_decay_mode: damping}
        n_critic_epochs: 5
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
  # ACKTR with the critic fitted by Adam in 5 epochs of 512 at 3e-3 and log_std stepped by its own damping 0.2: PPOKFAC's
  # ninth round's choice, which on Reacher passed the ceiling every K-FAC critic stopped at (docs/ablation.md, "The
  # ninth round"). Against the setting ACKTR's log_std rule takes (screen_acktr_log_std_step's or
  # final_acktr_log_std_exact's runs). The rule, written down before these runs: ACKTR's default becomes this setting
  # if its mean AUC over 1M steps is higher than that setting's on more of the three environments.
  screen_acktr_adam_critic:
    algos: [acktr]
    base: {acktr: *report}
    envs: [Reacher-v5, InvertedDoublePendulum-v5, Hopper-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants: &acktr_adam_critic
      adam_critic_5x512+delta_0.01+free_damping_0.2:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2}
  # ACKTR with the ACKTR code's settings (openai/baselines old_acktr_cont), where sb3_kfac has them: its critic fitted
  # apart by 25 whole-batch K-FAC steps at 1e-3 (its value-function optimizer's other settings are the critic's defaults),
  # delta 0.002, the policy's momentum in the lr*(1-m) convention, its weight decay in the damping, log_std by the damping
  # alone, GAE lambda 0.97, rewards not scaled, the previous observation beside the observation (zero at a reset).
  # Not settings here: its critic's own inputs (the step index, the action's mean and std) and ELU units, its Monte-Carlo
  # value targets, its cold start (docs/ablation.md, "ACKTR against the published ACKTR"). Evaluated as
  # final_acktr_evaluated, so that the TD3 paper's own measure stands beside the published figures. The rule, written
  # down before these runs: ACKTR's default becomes this setting if its mean AUC over 1M steps is higher than that of the
  # setting the rules above take on more of the three environments.
  screen_acktr_code:
    algos: [acktr]
    base: {acktr: *report}
    envs: [InvertedDoublePendulum-v5, Hopper-v5, Reacher-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    eval_freq: 10000
    variants:
      acktr_code:
        critic_fit: kfac
        n_critic_epochs: 25
        critic_learning_rate: 0.001
        adaptive_lr_kwargs: {delta: 0.002}
        kfac_kwargs: {free_curvature: damping, dampening: 0.9, weight_decay_mode: damping}
        gae_lambda: 0.97
        normalize: "{'norm_obs': True, 'norm_reward': False}"
        env_wrapper:
          - gymnasium.wrappers.FrameStackObservation: {stack_size: 2, padding_type: zero}
  # ACKTR's 0.8.0 defaults with the policy's momentum in the ACKTR code's lr*(1-m) convention (dampening 0.9): the
  # buffer's steady-state step is then the step kl_clip bounds, and the first steps are a tenth as long at the same eta.
  # At the defaults the largest KL of ACKTR's first 10 updates is 12-890 times delta, with nu 0.85 or above
  # (docs/ablation.md, "ACKTR against the published ACKTR"). Against the setting ACKTR's rules take (screen_acktr_adam_critic's runs,
  # seeds 0-2). The rule, written down before these runs: ACKTR's default becomes this setting if its mean AUC over 1M
  # steps is higher than that setting's on more of the three environments.
  screen_acktr_dampening:
    algos: [acktr]
    base: {acktr: *report}
    envs: [InvertedDoublePendulum-v5, Hopper-v5, Reacher-v5]
    seeds: [0, 1, 2]
    n_timesteps: 1000000
    variants:
      adam_critic_5x512+delta_0.01+free_damping_0.2+dampening_0.9:
        critic_fit: adam
        n_critic_epochs: 5
        critic_batch_size: 512
        critic_learning_rate: 0.003
        adaptive_lr_kwargs: {delta: 0.01}
        kfac_kwargs: {free_curvature: damping, free_damping: 0.2, dampening: 0.9}
  # ACKTR's defaults on 5 more seeds, evaluated: the TD3 paper's measure is the maximum over evaluations of the mean
  # over seeds of 10 deterministic episodes, every 5k steps there, every 10k here (docs/ablation.md, "ACKTR against
  # the published ACKTR"). ACKTR's rules stay on seeds 0-2. The setting they take: the critic fitted by Adam with log_std
  # by its own damping 0.2 (screen_acktr_adam_critic's), which the ACKTR code's settings led on InvertedDoublePendulum
  # alone. ACKTR's default since 0.8.0.
  final_acktr_evaluated:
    algos: [acktr]
    base: {acktr: *report}
    envs: [InvertedDoublePendulum-v5, Reacher-v5, Hopper-v5]
    seeds: [3, 4, 5, 6, 7]
    n_timesteps: 1000000
    eval_freq: 10000
    variants: *acktr_adam_critic
