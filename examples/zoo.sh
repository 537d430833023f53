#!/usr/bin/env bash
# The rl-zoo3 command lines for sb3_kfac's algorithms (pip install -e ".[zoo]").
# `sb3-kfac` is rl-zoo3's train/enjoy with ppokfac, acktr and pposgd registered and their hyperparameters
# packaged (sb3_kfac/zoo/hyperparams/*.yml); `python -m sb3_kfac.zoo` is the same. Every rl-zoo3 option works.
# TIMESTEPS, TRIALS and SEEDS shorten the runs (the tests run this file with tiny values).
set -euo pipefail
TIMESTEPS=${TIMESTEPS:-1000000}
TRIALS=${TRIALS:-50}
SEEDS=${SEEDS:-"0 1"}

# PPOKFAC on Hopper-v5 with the packaged entry (the package's defaults): progress bar, TensorBoard logs in runs/, the model in logs/
sb3-kfac train --algo ppokfac --env Hopper-v5 -n "$TIMESTEPS" --seed 0 --progress -tb runs/
# replay the last run (drop --no-render on a machine with a display)
sb3-kfac enjoy --algo ppokfac --env Hopper-v5 -f logs/ --no-render -n 1000

# ACKTR and PPOSGD, two seeds, checkpoints every 100k steps, evaluation every 50k
for algo in acktr pposgd; do
  for seed in $SEEDS; do
    sb3-kfac train --algo "$algo" --env HalfCheetah-v5 -n "$TIMESTEPS" --seed "$seed" --save-freq 100000 --eval-freq 50000
  done
done

# override entries from the command line: 4 epochs, a larger trust region, more K-FAC damping
sb3-kfac train --algo ppokfac --env Hopper-v5 -n "$TIMESTEPS" \
  -params n_epochs:4 adaptive_lr_kwargs:"dict(delta=0.005)" kfac_kwargs:"dict(damping=0.03)"
# Swimmer with the learning rate decayed linearly instead of adapted (the report's Section 4.1 variant)
sb3-kfac train --algo ppokfac --env Swimmer-v5 -n "$TIMESTEPS" -params adaptive_lr:False learning_rate:"'lin_0.03'"

# hyperparameter search over the K-FAC knobs (learning rate, delta, damping, KL clip, epochs, batch)
sb3-kfac train --algo ppokfac --env Hopper-v5 -n "$TIMESTEPS" -optimize --n-trials "$TRIALS" --n-jobs 1 \
  --sampler tpe --pruner median --no-optim-plots

# your own hyperparameter file instead of the packaged one
cat > my_ppokfac.yml <<'YAML'
Hopper-v5:
  normalize: true
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 4096
  n_epochs: 1
  learning_rate: 0.03
YAML
sb3-kfac train --algo ppokfac --env Hopper-v5 -n "$TIMESTEPS" --conf-file my_ppokfac.yml
