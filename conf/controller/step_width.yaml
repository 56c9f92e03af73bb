# walker3d, step width (spec section 4): phi_ha, the swing hip's abduction set at mid-stance, by
# full-state feedback u = u* - K (x - x*) on the mid-stance section state (u* from the gait search).
name: step_width
robot: walker3d
section: midstance
inputs: [hip_abduction]
nominal: null
limits: [[-0.40, 0.25]]     # rad; chosen: the gait's is -0.08 (0.15 m steps); beyond this the legs cross or splay
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [0.02]         # rad; chosen
