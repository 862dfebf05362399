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
  callbacks:
    new_run_dir:  # a Ctrl-C during start-up takes away the directory Hydra made
      _target_: ber_torchrl.launch.NewRunDir
  help:
    app_name: train.py
    template: |-
      python train.py [key=value ...]: train one run (python train.py -m ... for a sweep).

      Back-stepping Experience Replay (BER) and its baselines on the bit-flip game and the
      soft snake robot. Writes config.yaml, metrics.csv, summary.json, checkpoint.pt and
      run.rrd into outputs/<task>/<algo>/seed<seed>_<time>/ (or hydra.run.dir=DIR).

      Main keys (all of them: the dataclasses in ber_torchrl/config/; docs/cli.md):
        algo=dqn|ddpg|td3|sac|ppo|her|ber|ber_her|ber_distil|ber_handoff|ber_her_handoff
                                                     the learner and its replay (conf/algo/)
        task=bitflip|fixed_target|random_target      the bit flip, or the snake robot
        task=fetch_reach|point_maze|point_maze_open  gymnasium-robotics (pip install -e ".[robotics]")
        task=plugin +task.env._target_=mypkg.MyEnv   an env of your own (docs/own_env.md)
        seed=0   epochs=2000   task.n_bits=8   algo.base=auto|dqn|ddpg|td3|sac
        algo.td3.policy_delay=2   algo.dqn.eps_end=0.05  each learner's own keys: algo.<base>.*
        +algo.learner._target_=mypkg.make_it         a learner of your own (docs/own_learner.md)
        task.num_envs=1   task.robot.wiring=per_actuator|per_section   (the snake)
        checkpoint_every=100   checkpoint_minutes=5   progress_seconds=60
        logger=csv|tensorboard|wandb|[tensorboard,wandb]   TorchRL's loggers (docs/runs.md "Loggers")
        resume=<run dir>|auto   overwrite=true       continue a run, or start afresh over one
        branch=<run dir> branch_epoch=N              replay a run to epoch N, then go on with
                                                     the other overrides (docs/runs.md "Counterfactual branches")

      Examples:
        python train.py algo=ber task=bitflip task.n_bits=12 seed=1
        python train.py resume=outputs/bitflip/ber/seed1_<time>   # after Ctrl-C, continue

      Ctrl-C (or SIGTERM) stops at the end of the epoch with a checkpoint (exit 130/143).
      A bad value, key or directory stops before any work with one line naming it (exit 2);
      a directory another run is using, with its PID (exit 4). All exit codes: docs/cli.md.
      Hydra's own options: python train.py --hydra-help; the composed config: --cfg job.
  run:
    # resume=<run dir> continues in that directory; otherwise a new one per run
    dir: ${run_dir:${resume},'outputs/${task.name}/${algo.name}/seed${seed}_${now:%Y-%m-%d_%H-%M-%S}'}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${task.name}_${algo.name}_seed${seed}_${hydra.job.num}
  job:
    chdir: false
