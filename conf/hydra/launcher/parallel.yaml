# The default multirun launcher: jobs in parallel local processes (Hydra's joblib plugin).
defaults:
  - joblib

n_jobs: 2                  # parallel sweep jobs (each may start executor.workers processes)
