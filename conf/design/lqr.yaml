# Discrete-time LQR on the step-to-step linearization (Drake's DiscreteTimeLinearQuadraticRegulator).
name: lqr
lqr:
  Q: 1.0        # state weight: a number (times identity) or the diagonal, one per state (chosen)
  R: 1.0        # input weight: a number (times identity) or the diagonal, one per input (chosen)
