# @package _global_
# The walker study's ground-height table at the normal speed: the five families by LQR, then CMA-ES from the
# LQR gain (population 30, up to 300 generations), one family after the other on both cores:
#   legsim -m +experiment=walker3d/table2
defaults:
  - override /robot: walker3d
  - override /disturbance: ground_height
  - override /design: cmaes
  - override /evaluation: walker3d
  - override /hydra/launcher: parallel
design:
  cmaes:
    population: 30          # the study's
    max_generations: 300    # the study ran 150-300
    sigma0: 0.3             # chosen: in units of the gain scale (|K_lqr| + 0.1 mean |K_lqr|)
    tolflatfitness: 20      # chosen: generations of a flat cost (h is quantized by the bisection) before stopping
    tolfunhist: 0.0         # chosen: no stop on a flat history of the best cost
executor:
  workers: 2                # a generation's 30 evaluations over both cores
hydra:
  launcher:
    n_jobs: 1               # the families one after the other (each uses both cores)
  sweeper:
    params:
      controller: step_width,foot_placement,ankle_roll,pushoff,all_inputs
