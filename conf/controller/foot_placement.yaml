# walker3d, foot placement (spec section 4): phi_ha and phi_hf (where the swing foot lands sideways and
# forward), decided at mid-stance by full-state feedback on the section state (u* from the gait search).
name: foot_placement
robot: walker3d
section: midstance
inputs: [hip_abduction, hip_flexion_target]
nominal: null
limits: [[-0.40, 0.25], [0.20, 1.30]]   # rad; chosen (the gait's phi_hf is 0.72 at 1.25 m/s)
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [0.02, 0.05]               # rad; chosen
