# Drake's CompassGait defaults (pydrake.examples.CompassGaitParams); "chosen" marks ours.
name: compass_gait
params:
  mass_hip: 10.0            # kg
  mass_leg: 5.0             # kg
  length_leg: 1.0           # m
  center_of_mass_leg: 0.5   # m from the hip (equal to 0.5 m from the foot)
  gravity: 9.81             # m/s^2
  slope: 0.0525             # rad
  min_hip_height: 0.5       # m; chosen: a hip lower than this above the stance foot is a fall
  max_step_time: 3.0        # s; chosen: no strike within this is a stall
  x_guess: [-0.219, 0.543, 1.09, -0.717]   # [rad, rad, rad/s, rad/s] just after the strike
