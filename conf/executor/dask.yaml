# Evaluate a CMA-ES generation on a Dask distributed cluster: the scheduler at `address`
# (e.g. tcp://scheduler:8786), or a LocalCluster of n_workers processes when address is null.
# Results are identical to executor=local for the same seed.
name: dask
address: null
n_workers: 2              # LocalCluster only
threads_per_worker: 1     # LocalCluster only
retries: 2                # a task whose worker died is run again up to this many times
