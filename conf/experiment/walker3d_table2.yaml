# @package _global_
# The 3-D walker study's ground-height table (spec walker3d.md section 7, normal speed): the five
# once-per-step families, each by LQR and then CMA-ES seeded with it (population 30, up to 300
# generations), against random ground-height patches, 100-step bouts. One command:
#   python -m pipeline -m +experiment=walker3d_table2
# runs the five families one after the other, each CMA-ES generation spread over two worker
# processes; the sweep's index.html sets ours beside the study's (LQR = CMA-ES generation 0, the
# LQR gain on the same pattern). Sweepable: robot.params.gait=slow, +experiment=walker3d_wide, ...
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
    tolflatfitness: 20      # chosen: generations with a flat cost (h is quantized by the 5 % bisection) before stopping
    tolfunhist: 0.0         # chosen: no stop on a flat history of the best cost (with pycma's 1e-12 the step-width
                            # run stopped after 10 generations on a plateau of h; the study ran 150-300)
executor:
  workers: 2                # a generation's 30 evaluations over both cores
hydra:
  launcher:
    n_jobs: 1               # the families one after the other (each uses both cores)
  sweeper:
    params:
      controller: step_width,foot_placement,ankle_roll,pushoff,all_inputs
