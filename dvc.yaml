# `dvc repro` rebuilds the published studies from scratch; a second `dvc repro` does nothing.
# Each stage is one command of the README or its docs/; its report and Parquet artifacts land in results/.
stages:
  smoke:
    # every stage of the pipeline on tiny budgets (about a minute)
    cmd: python -m pipeline +experiment=smoke store=results/smoke/artifacts hydra.run.dir=results/smoke
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/smoke:
          cache: false
  compass_gait:
    # the compass-gait study: LQR and CMA-ES designs against random ground-height patches
    cmd: python -m pipeline -m +experiment=compass_gait design=lqr,cmaes store=results/compass_gait/artifacts hydra.sweep.dir=results/compass_gait/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/compass_gait:
          cache: false
  planar_biped_gaits:
    # the planar biped study: Nominal, NS_4cm and S_4cm designed, walked on 100 terrains each,
    # and the efficiency table; the sweep index holds the tables beside the study's
    cmd: python -m pipeline -m +experiment=planar_biped_gaits store=results/planar_biped/artifacts hydra.sweep.dir=results/planar_biped/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/planar_biped:
          cache: false
  planar_biped_no_retraction:
    # the same three gaits designed without the swing-leg retraction constraints (a measured variant:
    # docs/planar_biped.md); the sweep index holds the tables beside the study's
    cmd: python -m pipeline -m "+experiment=[planar_biped_gaits,planar_biped_no_retraction]" executor.workers=2 store=results/planar_biped_no_retraction/artifacts hydra.sweep.dir=results/planar_biped_no_retraction/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/planar_biped_no_retraction:
          cache: false
  walker3d_lqr:
    # the 3-D walker's five once-per-step families by LQR, both disturbances, both speeds (20 jobs);
    # the sweep index holds the table beside the study's and the bar chart
    cmd: python -m pipeline -m +experiment=walker3d_lqr store=results/walker3d_lqr/artifacts hydra.sweep.dir=results/walker3d_lqr/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_lqr:
          cache: false
  walker3d_table2:
    # the study's ground-height table at the normal speed: five families, LQR then CMA-ES (population 30,
    # up to 300 generations); 1 h 23 min on 2 cores (docs/performance.md, 2026-12-16)
    cmd: python -m pipeline -m +experiment=walker3d_table2 store=results/walker3d_table2/artifacts hydra.sweep.dir=results/walker3d_table2/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_table2:
          cache: false
  walker3d_lqr_study_like:
    # the same LQR grid under the three model variants with which our LQR ranks the single families as the
    # study does (conf/experiment/walker3d_study_like.yaml; docs/walker3d.md); about a minute
    cmd: python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_study_like]" store=results/walker3d_lqr_study_like/artifacts hydra.sweep.dir=results/walker3d_lqr_study_like/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_lqr_study_like:
          cache: false
  walker3d_lqr_toe_off_checked:
    # the LQR grid on the model with the spec's falls checked where every phase starts and the ankle spring at
    # 200 N m/rad (conf/experiment/walker3d_toe_off_checked.yaml; docs/walker3d.md, "3-D walker on the toe-off-checked
    # model"); 5 min 35 s on 2 cores (2026-12-21)
    cmd: python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_toe_off_checked]" store=results/walker3d_lqr_toe_off_checked/artifacts hydra.sweep.dir=results/walker3d_lqr_toe_off_checked/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_lqr_toe_off_checked:
          cache: false
  walker3d_lqr_weights_toe_off_checked:
    # that LQR grid at two smaller input weights (design.lqr.R = 0.01, 0.001 against the default 1): how the
    # LQR ranking depends on R, which the study does not give (docs/walker3d.md, "3-D walker on the toe-off-checked model");
    # 40 jobs, 14 min 6 s on 2 cores beside other runs, limit cycles from the store (2026-12-21)
    cmd: python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_toe_off_checked]" design.lqr.R=0.01,0.001 store=results/walker3d_lqr_weights_toe_off_checked/artifacts hydra.sweep.dir=results/walker3d_lqr_weights_toe_off_checked/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_lqr_weights_toe_off_checked:
          cache: false
  walker3d_table2_toe_off_checked:
    # the study's ground-height table on that model: five families, LQR then CMA-ES scored on a new draw each
    # generation and kept to stable gains, 80 generations; 26 min 53 s on 2 cores (2026-12-21)
    cmd: python -m pipeline -m "+experiment=[walker3d_table2,walker3d_toe_off_checked]" design.cmaes.patterns=per_generation design.cmaes.max_generations=80 design.cmaes.stable_only=true store=results/walker3d_table2_toe_off_checked/artifacts hydra.sweep.dir=results/walker3d_table2_toe_off_checked/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_table2_toe_off_checked:
          cache: false
  walker3d_table2_toe_off_checked_300:
    # the same table from the LQR gains at input weight R = 0.01 (the study gives none; docs/walker3d.md, "3-D walker on the
    # toe-off-checked model", every weight we ran) for the study's 300 generations: the README's status table;
    # 1 h 16 min on 2 cores in one sweep from an empty store (2026-12-22; 2 h 32 min on 2026-12-21/22 in three
    # sweeps, a slower machine, the tolerance search from 4 mm). The preset is docs/walker3d.md's long command, key for key
    cmd: python -m pipeline -m +experiment=walker3d_table2_toe_off_checked store=results/walker3d_table2_toe_off_checked_300/artifacts hydra.sweep.dir=results/walker3d_table2_toe_off_checked_300/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_table2_toe_off_checked_300:
          cache: false
  walker3d_fig6_toe_off_checked:
    # the study's Fig. 6 with CMA-ES on that model: the five families, LQR then CMA-ES (the status table's settings at
    # 80 generations), under ground height and the lateral impulse at both speeds (20 jobs); docs/walker3d.md, "All
    # five families from the R = 0.01 seeds, both speeds, both disturbances": 1 h 43 min on 2 cores as four
    # sweeps (2026-12-22/23, two machines); not run as this one stage
    cmd: python -m pipeline -m +experiment=walker3d_fig6_toe_off_checked store=results/walker3d_fig6_toe_off_checked/artifacts hydra.sweep.dir=results/walker3d_fig6_toe_off_checked/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_fig6_toe_off_checked:
          cache: false
  walker3d_spring_hip_table:
    # the study's spring-like-hip table: the five families by LQR then CMA-ES under ground height at the normal speed, on
    # our default model with the spring-like hip (the toe-off-checked model has no gait at its gains), the status
    # table's design settings for 80 generations
    cmd: python -m pipeline -m +experiment=walker3d_spring_hip_table store=results/walker3d_spring_hip_table/artifacts hydra.sweep.dir=results/walker3d_spring_hip_table/runs
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_spring_hip_table:
          cache: false
  walker3d_figures_toe_off_checked:
    # the study's other figures on that model with the LQR gains at R = 0.01 (docs/walker3d.md, "3-D walker on the toe-off-checked
    # model", "The study's other figures on this model"): the five families at 0.15 and 0.20 m steps with the work per step at 2.9 % of the
    # leg, their multipliers and gait sensitivity norms (the findings test whether either ranks the tolerances); the
    # bout-length convergence (Fig. 5); the reduced-order push-off by regression and CMA-ES (the study's one-gain law,
    # with the step period, with every local sensor; CMA-ES as the table's: a new draw each generation, stable gains).
    # 4 min 52 s on 2 cores from an empty store (2026-12-23). The spring-like hip has no gait on this model (the
    # docs/walker3d.md says where it ends)
    cmd:
      - python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_toe_off_checked]" design.lqr.R=0.01 disturbance=ground_height robot.params.gait=normal "evaluation.energy_magnitudes=[0.0316]" robot.params.target_step_width=0.15,0.20 store=results/walker3d_figures_toe_off_checked/artifacts hydra.sweep.dir=results/walker3d_figures_toe_off_checked/width
      - python -m pipeline "+experiment=[walker3d_convergence,walker3d_toe_off_checked]" design.lqr.R=0.01 store=results/walker3d_figures_toe_off_checked/artifacts hydra.run.dir=results/walker3d_figures_toe_off_checked/convergence
      - python -m pipeline +experiment=walker3d_reduced_toe_off_checked store=results/walker3d_figures_toe_off_checked/artifacts hydra.run.dir=results/walker3d_figures_toe_off_checked/reduced
      - python -m pipeline +experiment=walker3d_reduced_toe_off_checked "controller.sensors=[step_period,ankle_roll_rate]" store=results/walker3d_figures_toe_off_checked/artifacts hydra.run.dir=results/walker3d_figures_toe_off_checked/reduced_period
      - python -m pipeline +experiment=walker3d_reduced_toe_off_checked "controller.sensors=[step_period,toe_pitch,ankle_pitch,ankle_roll,toe_pitch_rate,ankle_pitch_rate,ankle_roll_rate]" store=results/walker3d_figures_toe_off_checked/artifacts hydra.run.dir=results/walker3d_figures_toe_off_checked/reduced_local
    deps:
      - conf
      - pipeline
      - plants
      - reports
    outs:
      - results/walker3d_figures_toe_off_checked:
          cache: false
