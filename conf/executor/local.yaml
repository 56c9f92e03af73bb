# Evaluate a CMA-ES generation in local worker processes (loky); 1 = in this process.
name: local
workers: 2
