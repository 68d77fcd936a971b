# Sharded stages run their chunks as Ray tasks: a local Ray instance, or a cluster (address: ray://host:10001 or auto).
kind: ray
address: null
num_cpus: null
