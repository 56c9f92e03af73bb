# Kim & Collins' 3-D walker (plants/walker3d.py, plants/walker3d_model.py): the study's model
# (../shared/spec/walker3d.md section 1) where it gives values; "chosen" marks ours, with the reason.
#   python -m pipeline robot=walker3d                       # the normal gait (1.25 m/s, 0.70 m steps)
#   python -m pipeline robot=walker3d robot.params.gait=slow   # 1.00 m/s, 0.63 m steps
#   python -m pipeline +experiment=walker3d_wide | +experiment=walker3d_spring_hip   # the variants
defaults:
  - override /controller@_global_.controller: pushoff   # the walker's default family and evaluation (the command line's
  - override /evaluation@_global_.evaluation: walker3d  #   controller=... and evaluation=... win)
  - _self_
name: walker3d
params:
  pelvis_mass: 54.0          # kg, head, arms and trunk
  pelvis_inertia: 10.0       # kg m^2 about roll and yaw; chosen: none about the hip axis (there is one hip flexion
                             # joint, so the pelvis' pitch is not a degree of freedom: its mass on the hip axis
                             # makes the strike and the leg swap independent of which leg carries it)
  hip_width: 0.30            # m
  leg_mass: 10.0             # kg
  leg_length: 1.0            # m, hip to ankle
  leg_com_from_hip: 0.30     # m
  leg_inertia: 0.8333333333333334   # kg m^2; chosen: a uniform slender rod of 10 kg and 1 m about its centre (m L^2 / 12),
                                    # transverse; none about the leg's own axis
  heel_to_toe: 0.25          # m
  ankle_to_toe: 0.19         # m, horizontal
  sole_to_ankle: 0.09        # m
  foot_width: 0.10           # m, for the centre-of-pressure check (and foot_collision's, when on)
  gravity: 9.81              # m/s^2
  hip_kp: 150.0              # N m/rad; chosen: hip flexion PD toward phi_hf (the "high-gain" law; with 300 N m/rad
  hip_kd: 20.0               # N m s/rad   the normal gait needed a negative push-off offset: the hip put in the energy)
  ankle_stiffness: 400.0     # N m/rad; chosen: k_ank of the push-off law (about 5.4 N m/rad/kg, the order of the
                             # human ankle's quasi-stiffness in stance; the heel then rises in late stance)
  ankle_rest_angle: 0.15     # rad of plantarflexion; chosen: theta0 of the push-off law. Push-off's LQR tolerance
                             # depends on this pair: 0.60 % leg here, 1.9-3.3 % elsewhere on a grid of k_ank and theta0
                             # (+experiment=walker3d_ankle_spring; theta0 = 0: +experiment=walker3d_ankle_neutral)
  pushoff_rate_width: 1.0    # rad/s; chosen: max(0, sign(rate)) of the push-off law smoothed as (1 + tanh(rate/1.0))/2.
                             # Chosen for integration speed: 0.1 gave 1,900 steps/s at 1e-6 in the benchmark, 1.0 gives
                             # about 2,200; the gait barely changes (tau_p 0.82 -> 1.15 N m), push-off rates are several rad/s
  roll_rest_angle: null      # rad; theta0 of the ankle roll law; null: the cycle's ankle roll just after heel strike (the
  roll_rest_rate: null       # rad/s   spec's), set after the gait search (nominal Kp = Kd = 0: the law does not shape the gait)
  min_pelvis_height: 0.6     # m; chosen: a lower pelvis is a fall (the pelvis or a leg reaches the ground)
  min_strike_distance: 0.05  # m; chosen: scuffing is ignored until the swing ankle is this far ahead of the stance
                             # ankle (straight legs bring the swing sole to the ground's height under the hip)
  swing_clearance: 0.005     # m; chosen: from there the sole must rise this far above the ground patch before it can
                             # strike (a sole grazing the ground there would strike or not by a 1e-6 rad change)
  lateral_impulse_at: toe_off   # strike | toe_off | before_strike; chosen: the study's lateral impulse comes at heel
                                # strike, but our double support (1 DOF) takes nearly all of an impulse there (100 N s a
                                # strike does not topple the uncontrolled gait), so it acts at toe-off, the end of double
                                # support (~0.08 s on); before_strike: in single support an instant before the impact, so a
                                # decision at the strike section sees it (compiled engine only)
  trailing_toe: hinge        # hinge | ball; the trailing toe in double support: hinge = pitch and yaw about the toe
                             # line (the spec's joints; double support then has 1 DOF); ball = pitch, yaw and roll about
                             # the toe's middle (a measured variant, not the spec's joints: 2 DOF, the study's count)
  foot_collision: false      # a measured variant, not one of the spec's falls: true makes the swing foot passing
                             # through the stance foot a fall (boxes heel_to_toe x foot_width from sole to ankle; the
                             # swing foot passes at mid-stance, where the abduction is set, 0.142 m to the side, so an
                             # inward jump of over 0.042 rad is a fall)
  phase_start_falls: false   # true: a fall guard already inside its region where a phase starts is a fall (a guard
                             # fires only on crossing into it, so a centre of pressure already off the foot at toe-off
                             # walked on: ankle roll Kp >= 150 N m/rad); the spec's reading, off so that the stored
                             # figures stand. With it on, the normal gait's bouts end at toe-off with the stance foot
                             # tipping onto its heel, and the study-like model has no gait (found 2026-12-18, docs/walker3d.md,
                             # "3-D walker: the model and its gaits")
  max_step_time: 3.0         # s; chosen: no mid-stance by then is a stall
  constraint_stabilization: 0.0   # 1/s, Baumgarte rate on the double-support constraints (0: none)
  gait: normal               # slow | normal: which targets the limit cycle meets
  target_speed: {slow: 1.00, normal: 1.25}        # m/s, the study's
  target_step_length: {slow: 0.63, normal: 0.70}  # m, the study's
  target_step_width: 0.15    # m, the study's nominal (0.20 in walker3d_wide)
  # Guess of the section state [ankle roll, hip flexion, stance hip abduction, ankle pitch rate, ankle roll rate,
  # hip flexion rate] and inputs [phi_hf, phi_ha, roll Kp, roll Kd, tau_p]: the normal gait found with these values
  x_guess: [0.103245, 0.002841, -0.079243, 1.219386, -0.072918, 6.422408]
  u_guess: [0.720897, -0.079243, 0.0, 0.0, 1.148873]
