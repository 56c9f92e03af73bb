# A deterministic probe: one step up of m (the first footfall's ground m higher, and it stays there);
# the tolerance is the largest m survived for evaluation.n_steps steps (no random pattern).
name: step_up
