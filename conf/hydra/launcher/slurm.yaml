# Send a multirun sweep to a Slurm cluster: python train.py -m hydra/launcher=slurm seed=0,1,2
# Edit partition and limits for your cluster; each job is one training run on one CPU task.
defaults:
  - submitit_slurm

timeout_min: 720
cpus_per_task: 2
mem_gb: 8
tasks_per_node: 1
nodes: 1
partition: null
array_parallelism: 64
