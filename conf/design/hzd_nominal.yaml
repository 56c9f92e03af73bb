# The nominal virtual-constraint gait (the study's "Nominal"): minimum positive joint work per
# distance J0 subject to periodicity and the gait constraints of spec section 3, by SNOPT
# (Drake's MathematicalProgram) over the Bezier coefficients beta, the phase range and the pre-impact phase rate,
# starting from controller.nominal and the robot's x_guess. Needs robot=planar_biped,
# controller=hzd_bezier, evaluation=terrain. See studies/planar_biped/gait_design.py.
name: hzd_nominal
gait:
  robust: none
  optimize: true             # false: no optimization, controller.nominal as given (design=hzd_given)
  robust_heights: [0.02, -0.02, 0.04, -0.04]   # m, the study's D without 0
  robust_weight: 100.0       # the study's w_j
  Q_position: 1.0            # chosen: deviation weight per position (rad^-2)
  Q_velocity: 0.1            # chosen: per velocity ((rad/s)^-2)
  R_torque: 1.0e-4           # chosen: per joint torque ((N m)^-2); 100 N m counts like 1 rad
  min_normal_force: 0.0      # N: vertical ground reaction positive
  friction: 0.6              # friction use at most
  min_phase_rate: 0.05       # rad/s: tau increases (chosen margin)
  clearance: 0.05            # m at mid-stance
  min_knee_bend: 22.0        # deg
  min_speed: 0.75            # m/s
  min_retraction: 7.0        # deg
  max_retraction_rate: -0.5  # dimensionless
  phase_range: fixed         # fixed: theta_min, theta_max (so the step length) held at controller.nominal's;
                             # free: design variables too (the study's fixed point includes them)
  phase_bounds: [0.05, 0.6]  # rad: a free range keeps -theta_min and theta_max each in [lo, hi] (chosen)
  sample_interval: 0.005     # s between trace samples of a step
  constraint_points: 41      # midpoints of 41 phase cells: where torque, ground reaction, phase rate and knees are constrained
  solver: snopt              # snopt or ipopt (both ship with the drake wheel)
  fd_step: 1.0e-5            # central differences of the simulated quantities
  max_iterations: 300        # major iterations (SNOPT) or iterations (IPOPT)
  tolerance: 1.0e-4          # optimality tolerance
  constraint_tolerance: 1.0e-6
  fall_penalty: 1000.0
  start: given               # where a robust gait's design starts: given (controller.nominal and the robot's
                             # x_guess, as this gait's does) or nominal (this gait's design)
  start_perturbation: 0.0    # the start's beta times 1 + this: how far the design's end moves with its start
