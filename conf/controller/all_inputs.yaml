# walker3d, all five once-per-step inputs (spec section 4) by full-state feedback at mid-stance
# (the study decides each at its own time: phi_ha, phi_hf at mid-stance, Kp, Kd, tau_p just after heel
# strike; a run has one Poincare section, so all five are decided at mid-stance here; section: strike
# would decide all five at heel strike).
name: all_inputs
robot: walker3d
section: midstance
inputs: [hip_abduction, hip_flexion_target, ankle_roll_kp, ankle_roll_kd, pushoff_torque]
nominal: null
limits: [[-0.40, 0.25], [0.20, 1.30], [-300.0, 300.0], [-30.0, 30.0], [-150.0, 150.0]]   # chosen, as in the one-family files
input_scale: [0.02, 0.05, 50.0, 5.0, 5.0]
