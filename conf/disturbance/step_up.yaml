# A deterministic probe: one step up of m (the first footfall's ground m higher, and it stays there);
# the tolerance is the largest m survived for evaluation.n_steps steps (no random pattern). On the
# walker it measures how high a patch the swing sole can rise above (the clearance rule).
name: step_up
