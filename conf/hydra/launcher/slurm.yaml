# Sweeps on a SLURM cluster through submitit: `legsim -m hydra/launcher=slurm
# hydra.launcher.partition=<yours> ...`. Every job reads and writes the shared artifact store
# (`store=` must be on a file system all nodes see); a job that needs an artifact another
# job is computing waits for it (a file lock on the key) instead of computing it again.
defaults:
  - submitit_slurm

partition: null            # your SLURM partition
timeout_min: 120           # per job
cpus_per_task: 2           # match executor.workers
mem_gb: 4                  # per job (a worker stays under 1 GiB on the compass gait)
nodes: 1
tasks_per_node: 1
array_parallelism: 64      # jobs of the sweep running at once
