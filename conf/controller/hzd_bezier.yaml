# Virtual constraints with Bezier outputs (hybrid zero dynamics), robot planar_biped. The
# once-per-step inputs are the Bezier coefficients beta (4 outputs x (M - 1)) and the phase
# range [theta_min, theta_max] of the step (tau = 0 and 1; it sets the step length); alpha0
# and alpha1 are re-fitted after every impact so the outputs and their rates start at zero.
# nominal: a hand-designed gait, the designs' starting point: torso leaning 0.05 rad forward,
# stance knee 0.42 rad, swing knee 1.3 rad mid-swing, 0.02 rad swing-leg retraction, phase
# -/+0.28 rad; it walks at 0.84 m/s with 0.47 m steps (pd law).
name: hzd_bezier
robot: planar_biped
inputs: all               # every input of the robot: beta_<output>_<k>, k = 2..M, output-major, then theta_min, theta_max
nominal: [-0.106, 0.006, 0.118, 0.230,      # LA_st (rad)
          0.006, -0.106, -0.238, -0.330,    # LA_sw
          0.420, 0.420, 0.420, 0.420,       # KA_st
          1.300, 1.300, 0.420, 0.420,       # KA_sw
          -0.28, 0.28]                      # theta_min, theta_max (rad)
limits: [-3.2, 3.2]       # rad: a commanded coefficient is clipped to this range
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
