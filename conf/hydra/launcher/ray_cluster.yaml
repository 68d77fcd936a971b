# Preset: run a sweep's jobs on an existing Ray cluster (pip install 'motorlab[ray]').
#   RAY_ADDRESS=ray://head:10001 motorlab run -m hydra/launcher=ray_cluster ...
# The store must be on a filesystem every node sees: MOTORLAB_STORE=/shared/motorlab-store
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,auto}
  remote:
    num_cpus: 2
