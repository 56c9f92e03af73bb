# The reference engine: Drake's Simulator over the MultibodyPlant with witness functions.
name: drake
settings:
  integrator: runge_kutta5
  accuracy: 1.0e-10
  max_step: 0.05
  min_step: 1.0e-12
  max_integrator_steps: 200000
