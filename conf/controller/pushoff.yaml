# walker3d, ankle push-off (spec section 4): tau_p, the push-off torque offset, by full-state feedback
# u = u* - K (x - x*) on the mid-stance section state. u* is the gait search's (nominal: null).
# The study decides this family just after heel strike; our step map's only section is mid-stance,
# so the offset is decided half a step later, just before the push-off it shapes (README "3-D walker").
name: pushoff
robot: walker3d
section: midstance
inputs: [pushoff_torque]
nominal: null
limits: [[-150.0, 150.0]]   # N m; chosen (the gait's offset is a few N m; the study gives no bound)
input_scale: [5.0]          # N m; chosen: LQR's R is divided by its square, finite differences scale with it
