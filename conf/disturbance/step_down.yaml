# A deterministic probe: one step down of m (the first footfall's ground m lower, and it stays there);
# the tolerance is the largest m survived for evaluation.n_steps steps (no random pattern).
name: step_down
