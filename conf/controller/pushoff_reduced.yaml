# walker3d, reduced-order push-off (spec section 4): tau_p = tau_p* - K (qdot_ai - qdot_ai*), one gain on
# the stance ankle's eversion (roll) rate at heel strike (just before the impact): a sensor a prosthesis has. Designed by
# design=regression_cmaes (regression on the full-state push-off law, then CMA-ES). Add sensors for a larger
# local law: the stance ankle's angles and rates (toe_pitch, ankle_pitch, ankle_roll and their _rate) and
# step_period, the period of the step that ended at this strike (naming it makes the strike state carry it:
# robot.params.period_in_state), e.g. controller.sensors=[step_period,ankle_roll_rate].
name: pushoff_reduced
robot: walker3d
section: strike
inputs: [pushoff_torque]
sensors: [ankle_roll_rate]
nominal: null
limits: [[-150.0, 150.0]]
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [5.0]
