# The SLURM code path (submitit), run on this machine: each job a separate process.
defaults:
  - submitit_local

timeout_min: 60
cpus_per_task: 1
mem_gb: 4
nodes: 1
tasks_per_node: 1
