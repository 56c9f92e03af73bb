# A MARLO-like planar five-link biped (plants/planar_biped/). The study gives the total mass (about 55 kg),
# 1 m legs, 50:1 harmonic drives and the 2.5 N m motor torque limit; every other value is chosen (marked).
# Use it with its controller family: legsim robot=planar_biped controller=hzd_bezier
name: planar_biped
params:
  mass_torso: 35.0          # kg; chosen
  mass_thigh: 6.0           # kg; chosen
  mass_shin: 4.0            # kg; chosen
  length_thigh: 0.5         # m; chosen: equal segments make the leg-angle outputs linear
  length_shin: 0.5          # m; chosen
  com_torso: 0.20           # m above the hip; chosen
  com_thigh: 0.20           # m below the hip; chosen
  com_shin: 0.20            # m below the knee; chosen
  inertia_torso: 1.5        # kg m^2 about the centre of mass; chosen
  inertia_thigh: 0.12       # kg m^2; chosen
  inertia_shin: 0.08        # kg m^2; chosen
  gear_ratio: 50.0          # harmonic drives
  rotor_inertia: 1.0e-4     # kg m^2; chosen (reflected: 0.25 kg m^2 at each joint)
  motor_torque_limit: 2.5   # N m (125 N m at the joint)
  gravity: 9.81             # m/s^2
  kp: 1111.1111111111111    # 1/s^2: (1/0.03)^2, the study's
  kd: 60.0                  # 1/s, the study's
  law: pd                   # pd (the study's evaluation law) or full (input-output linearization)
  bezier_degree: 5          # M
  phase_start: impact       # impact: theta_min re-set to the post-impact theta each step (tau = 0 after every
                            # impact; theta_max stays); designed: tau = 0 at the gait's theta_min
  min_hip_height: 0.6       # m; chosen: a lower hip is a fall
  min_strike_distance: 0.1  # m; chosen: a strike nearer the stance foot than this is a scuff (a fall)
  max_step_time: 2.0        # s; chosen: no strike by then is a stall
  ground_friction: 0.0      # > 0: the stance foot slips beyond this friction use, lifts off if it would pull (e.g. 0.8);
                            # 0: not checked
  # The hand-designed gait's fixed point (pd law), found by Newton on the step map:
  x_guess: [-0.0172482691188, -0.451390701603, 0.516183695634, -0.0372808870305, 0.458587797609,
            2.35978392393, -2.69324275764, 0.445940688701, 0.963113370264, -0.157449630984]
