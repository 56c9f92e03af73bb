# walker3d, ankle roll resistance (spec section 4): the roll law's gains Kp, Kd (nominal 0; the law
# tau = -Kp (theta - theta0) - Kd (thetadot - thetadot0) with theta0, thetadot0 the cycle's just after
# heel strike). Decided at heel strike, as the study does (the state just before the impact; see
# pushoff.yaml), they act on the stance that strike begins (section: midstance decides them at mid-stance,
# acting from there to the next mid-stance).
name: ankle_roll
robot: walker3d
section: strike
inputs: [ankle_roll_kp, ankle_roll_kd]
nominal: null
limits: [[-300.0, 300.0], [-30.0, 30.0]]   # N m/rad, N m s/rad; chosen. Negative gains are allowed: the nominal is 0
                                           # and a linear law needs both signs (the study does not say it clipped at 0)
limits_about: absolute      # absolute: limits in the input's units; nominal: offsets from u*
input_scale: [50.0, 5.0]                   # chosen
