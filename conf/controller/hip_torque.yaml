# Once-per-step hip torque offset, held constant through the step, decided just after the
# strike by u = u* - K (x - x*) with x the post-impact state.
name: hip_torque
robot: compass_gait
inputs: [hip_torque]      # names from the robot's input_names
nominal: [0.0]            # u* (N m): the passive gait
limits: [-5.0, 5.0]       # N m; a commanded input is clipped to this range (chosen)
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
