# The fast engine: the plant's equations generated through Drake's symbolic type and
# compiled with numba together with a Dormand-Prince 8(5,3) / 5(4) loop (plants/engines/compiled.py).
name: compiled
settings:
  method: dop853            # dop853 (faster at tight tolerances) or dp5
  tolerance: 1.0e-10        # relative and absolute error tolerance per integrator step
  first_step: 0.05          # s
  max_step: 0.25            # s
  min_step: 1.0e-12         # s; forced below this = solver failure
  max_integrator_steps: 100000
  zeno_period: 1.0e-3       # s; a strike sooner than this after the previous one is Zeno
  cache_dir: null           # null = $LEGSIM_CACHE or ~/.cache/legsim/codegen
