# walker3d, all five once-per-step inputs (spec section 4), each decided at its own time as the study does
# (section: per_input): step length and width (phi_hf, phi_ha) at mid-stance from the mid-stance state, the roll
# law's gains and the push-off offset (Kp, Kd, tau_p) just after heel strike from the state just before the
# impact; each decision also reads the inputs decided at the other section, which it holds (studies/walker3d/sections.py).
# LQR solves the period-2 system's periodic Riccati equation. section: midstance (or strike) decides all five
# at that one section instead.
name: all_inputs
robot: walker3d
section: per_input
inputs: [hip_abduction, hip_flexion_target, ankle_roll_kp, ankle_roll_kd, pushoff_torque]
nominal: null
limits: [[-0.40, 0.25], [0.20, 1.30], [-300.0, 300.0], [-30.0, 30.0], [-150.0, 150.0]]   # chosen, as in the one-family files
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [0.02, 0.05, 50.0, 5.0, 5.0]
