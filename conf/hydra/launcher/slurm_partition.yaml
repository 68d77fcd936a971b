# Preset: run a sweep's jobs as SLURM jobs (pip install 'motorlab[slurm]').
#   MOTORLAB_SLURM_PARTITION=gpu motorlab run -m hydra/launcher=slurm_partition ...
# The store must be on a filesystem every node sees: MOTORLAB_STORE=/shared/motorlab-store
defaults:
  - submitit_slurm

partition: ${oc.env:MOTORLAB_SLURM_PARTITION,compute}
timeout_min: 120
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 64
