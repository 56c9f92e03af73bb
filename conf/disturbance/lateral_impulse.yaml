# An impulse on the pelvis along its lateral axis once per step, uniform in [-m, m] (magnitude m in N s), drawn once
# per bout from the seed and scaled by the magnitude (walker3d). Where in the step it acts is
# robot.params.lateral_impulse_at: strike, toe_off (walker3d's default) or before_strike.
name: lateral_impulse
