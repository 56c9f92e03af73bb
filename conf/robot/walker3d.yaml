# Kim & Collins' 3-D walker (plants/walker3d/): the study's model where it gives values; "chosen" marks ours.
#   legsim robot=walker3d                        the normal gait (1.25 m/s, 0.70 m steps), push-off control
#   legsim robot=walker3d robot.params.gait=slow  1.00 m/s, 0.63 m steps
defaults:
  - override /controller@_global_.controller: pushoff   # the walker's default family and evaluation (the command
  - override /evaluation@_global_.evaluation: walker3d  #   line's controller=... and evaluation=... win)
  - _self_
name: walker3d
params:
  pelvis_mass: 54.0          # kg, head, arms and trunk
  pelvis_inertia: 10.0       # kg m^2 about roll and yaw; chosen: none about the hip axis (one hip flexion joint)
  hip_width: 0.30            # m
  leg_mass: 10.0             # kg
  leg_length: 1.0            # m, hip to ankle
  leg_com_from_hip: 0.30     # m
  leg_inertia: 0.8333333333333334   # kg m^2 about the leg's centre of mass, transverse; chosen: a uniform rod (m L^2 / 12)
  heel_to_toe: 0.25          # m
  ankle_to_toe: 0.19         # m, horizontal
  sole_to_ankle: 0.09        # m
  foot_width: 0.10           # m, for the centre-of-pressure check (and foot_collision's)
  gravity: 9.81              # m/s^2
  hip_kp: 150.0              # N m/rad; chosen: hip flexion PD toward phi_hf
  hip_kd: 20.0               # N m s/rad; chosen
  ankle_stiffness: 400.0     # N m/rad; chosen: k_ank of the push-off law
  ankle_rest_angle: 0.15     # rad of plantarflexion; chosen: theta0 of the push-off law
  pushoff_rate_width: 1.0    # rad/s; chosen: the push-off law's max(0, sign(rate)) smoothed as (1 + tanh(rate/width))/2
  roll_rest_angle: null      # rad; theta0 of the ankle roll law; null: the cycle's ankle roll just after heel strike
  roll_rest_rate: null       # rad/s; thetadot0 of the ankle roll law; null: the cycle's, likewise
  min_pelvis_height: 0.6     # m; chosen: a lower pelvis is a fall (the pelvis or a leg reaches the ground)
  min_strike_distance: 0.05  # m; chosen: scuffing is ignored until the swing ankle is this far ahead of the stance ankle
  swing_clearance: 0.005     # m; chosen: from there the sole must rise this far above the ground patch to strike
  lateral_impulse_at: toe_off   # strike | toe_off | before_strike; chosen: when the lateral impulse acts
                                # (before_strike: compiled engine only)
  trailing_toe: hinge        # hinge: pitch and yaw about the toe line (double support of 1 DOF) | ball: and roll (2 DOF)
  foot_collision: false      # true: the swing foot passing through the stance foot is a fall
  phase_start_falls: false   # true: a fall guard already inside its region where a phase starts is a fall
  max_step_time: 3.0         # s; chosen: no mid-stance by then is a stall
  constraint_stabilization: 0.0   # 1/s, Baumgarte rate on the double-support constraints (0: none)
  gait: normal               # slow | normal: which targets the limit cycle meets
  target_speed: {slow: 1.00, normal: 1.25}        # m/s, the study's
  target_step_length: {slow: 0.63, normal: 0.70}  # m, the study's
  target_step_width: 0.15    # m, the study's (0.20 in walker3d/wide_steps)
  # guess of the section state [ankle roll, hip flexion, stance hip abduction, ankle pitch rate, ankle roll rate,
  # hip flexion rate] (rad, rad/s) and of the inputs [phi_hf, phi_ha, roll Kp, roll Kd, tau_p]: the normal gait's
  x_guess: [0.103245, 0.002841, -0.079243, 1.219386, -0.072918, 6.422408]
  u_guess: [0.720897, -0.079243, 0.0, 0.0, 1.148873]
