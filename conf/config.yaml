# The run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>
defaults:
  - config_schema
  - algo: dqn
  - task: bitflip
  - override hydra/launcher: joblib  # -m sweeps run in parallel on local cores
  - _self_

hydra:
  run:
    dir: outputs/${task.name}/${algo.name}/seed${seed}_${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${task.name}_${algo.name}_seed${seed}_${hydra.job.num}
  job:
    chdir: false
