# walker3d, reduced-order push-off (spec section 4): tau_p = tau_p* - K (qdot_ai - qdot_ai*), one gain on
# the stance ankle's eversion (roll) rate at heel strike (just before the impact): a sensor a prosthesis has. Designed by
# design=regression_cmaes (regression on the full-state push-off law, then CMA-ES). Add sensors, e.g.
# [ankle_roll, ankle_roll_rate, ankle_pitch_rate], for a larger local law.
name: pushoff_reduced
robot: walker3d
section: strike
inputs: [pushoff_torque]
sensors: [ankle_roll_rate]
nominal: null
limits: [[-150.0, 150.0]]
input_scale: [5.0]
