# @package _global_
# A stiffer hip for the study-like walker (walker3d_study_like): hip PD 800 N m/rad, 80 N m s/rad instead of
# 150 and 20. The study gives no hip gains, only that the swing hip settles on target within 90 % of the stance
# period, and its push-off law's positive work per step at 2.9 % of the leg: 182.8 J (spec section 7), where
# ours with 150 / 20 is 88 J. On the line kd = kp / 10 (chosen), 800 / 80 is the gain whose work per step at
# that disturbance (push-off LQR) is nearest the study's: 176 J (600 / 60: 157 J, 1000 / 100: 191 J). Its swing
# hip settles within 2 % of its swing from 82 % of the step on, as spec section 2 asks, where 150 / 20 on this
# model does not (0.042 rad off at the strike). Measured 2026-12-18, docs/walker3d.md.
#   python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_study_like,walker3d_stiff_hip]" controller=step_width,foot_placement,ankle_roll
# The gait's push-off offset tau_p* is -178.8 N m, outside the push-off family's +-150 N m: push-off and all inputs
# need limits about it (the run says which; push-off: "controller.limits=[[-328.76,-28.76]]", docs/walker3d.md's runs),
# or controller.limits_about=nominal, which reads each family's limits as offsets from u* (exact to u*'s digits).
defaults:
  - override /robot: walker3d
robot:
  params:
    hip_kp: 800.0
    hip_kd: 80.0
    # the study-like model's normal gait with these gains, continued from 150 / 20 along kd = kp / 10
    x_guess: [0.0914430265, 0.595866448, -0.0750130738, 1.2490455, -0.00458888045, 1.72353736]
    u_guess: [0.733031613, -0.0750130738, 0, 0, -178.757086]
