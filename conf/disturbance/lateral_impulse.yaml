# An impulse on the pelvis along its lateral axis once per step, uniform in [-m, m] (magnitude
# m in N s), drawn once per bout from the seed and scaled by the magnitude (walker3d; spec section 6:
# at each heel strike). Where in the step it acts is robot.params.lateral_impulse_at: strike, toe_off
# (walker3d's default: at the strike our two contacts take the push; docs/walker3d.md, "3-D walker: the model and
# its gaits") or before_strike.
name: lateral_impulse
