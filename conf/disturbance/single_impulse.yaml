# A deterministic probe: one lateral impulse of m (N s) on the pelvis in the first step (walker3d: at toe-off,
# see robot.params.lateral_impulse_at), none after; the tolerance is the largest m survived for evaluation.n_steps.
name: single_impulse
