# A deterministic probe: every footfall m lower than the last (a staircase: an approximate downhill slope of
# m per step length); the tolerance is the largest m survived for evaluation.n_steps steps.
name: steps_down
