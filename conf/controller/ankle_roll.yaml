# walker3d, ankle roll resistance (spec section 4): the roll law's gains Kp, Kd (nominal 0; the law
# tau = -Kp (theta - theta0) - Kd (thetadot - thetadot0) with theta0, thetadot0 the cycle's just after
# heel strike). The study decides them just after heel strike; ours are decided at mid-stance and act
# from there to the next mid-stance (the late half of this stance and the early half of the next).
name: ankle_roll
robot: walker3d
section: midstance
inputs: [ankle_roll_kp, ankle_roll_kd]
nominal: null
limits: [[-300.0, 300.0], [-30.0, 30.0]]   # N m/rad, N m s/rad; chosen. Negative gains are allowed: the nominal is 0
                                           # and a linear law needs both signs (the study does not say it clipped at 0)
input_scale: [50.0, 5.0]                   # chosen
