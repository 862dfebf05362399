# The run: python train.py algo=<algo> task=<task> seed=<seed> epochs=<epochs>
defaults:
  - config_schema
  - algo: dqn
  - task: bitflip
  - optional tuning: ${task}  # per-task learner settings (conf/tuning/), after algo
  - override hydra/launcher: joblib  # -m sweeps run in parallel on local cores
  - override hydra/job_logging: stdout  # the run directory holds only the run's own files
  - _self_

hydra:
  output_subdir: null
  run:
    # resume=<run dir> continues in that directory; otherwise a new one per run
    dir: ${run_dir:${resume},'outputs/${task.name}/${algo.name}/seed${seed}_${now:%Y-%m-%d_%H-%M-%S}'}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${task.name}_${algo.name}_seed${seed}_${hydra.job.num}
  job:
    chdir: false
