# walker3d, ankle push-off (spec section 4): tau_p, the push-off torque offset, by full-state feedback
# u = u* - K (x - x*) on the section state at heel strike, as the study decides it: the state just
# before the impact (10 numbers; section: midstance decides it from the 6 mid-stance states instead,
# half a step later). The offset then acts from that strike to the next (the trailing ankle's push in
# double support, then this stance's push-off). u* is the gait search's (nominal: null).
name: pushoff
robot: walker3d
section: strike
inputs: [pushoff_torque]
nominal: null
limits: [[-150.0, 150.0]]   # N m; chosen (the gait's offset is a few N m; the study gives no bound)
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [5.0]          # N m; chosen: LQR's R is divided by its square, finite differences scale with it
