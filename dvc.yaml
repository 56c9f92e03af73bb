# `dvc repro` rebuilds the studies from scratch; a second `dvc repro` does nothing. Each stage is a command of
# docs/studies/; its reports and Parquet artifacts land in results/.
stages:
  smoke:
    # every stage of the default study on tiny budgets (about a minute)
    cmd: legsim +experiment=smoke store=results/smoke/artifacts hydra.run.dir=results/smoke
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/smoke:
          cache: false
  compass_gait:
    # the compass gait: LQR and CMA-ES designs against random ground height
    cmd: legsim -m +experiment=compass_gait/lqr_cmaes design=lqr,cmaes store=results/compass_gait/artifacts hydra.sweep.dir=results/compass_gait/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/compass_gait:
          cache: false
  planar_biped_gaits:
    # the planar biped study: Nominal, NS_4cm and S_4cm designed, walked on 100 terrains each, the efficiency table
    cmd: legsim -m +experiment=planar_biped/gaits store=results/planar_biped/artifacts hydra.sweep.dir=results/planar_biped/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/planar_biped:
          cache: false
  planar_biped_no_retraction:
    # the same three gaits designed without the swing-leg retraction constraints
    cmd: legsim -m "+experiment=[planar_biped/gaits,planar_biped/no_retraction]" executor.workers=2 store=results/planar_biped_no_retraction/artifacts hydra.sweep.dir=results/planar_biped_no_retraction/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/planar_biped_no_retraction:
          cache: false
  walker3d_lqr:
    # the walker's five families by LQR, both disturbances, both speeds (20 jobs)
    cmd: legsim -m +experiment=walker3d/lqr store=results/walker3d_lqr/artifacts hydra.sweep.dir=results/walker3d_lqr/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_lqr:
          cache: false
  walker3d_table2:
    # the walker study's ground-height table: five families, LQR then CMA-ES (up to 300 generations)
    cmd: legsim -m +experiment=walker3d/table2 store=results/walker3d_table2/artifacts hydra.sweep.dir=results/walker3d_table2/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_table2:
          cache: false
  walker3d_lqr_ball_toe:
    # the LQR grid on the ball-toe walker
    cmd: legsim -m "+experiment=[walker3d/lqr,walker3d/ball_toe]" store=results/walker3d_lqr_ball_toe/artifacts hydra.sweep.dir=results/walker3d_lqr_ball_toe/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_lqr_ball_toe:
          cache: false
  walker3d_lqr_phase_start_falls:
    # the LQR grid on the phase-start-falls walker
    cmd: legsim -m "+experiment=[walker3d/lqr,walker3d/phase_start_falls]" store=results/walker3d_lqr_phase_start_falls/artifacts hydra.sweep.dir=results/walker3d_lqr_phase_start_falls/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_lqr_phase_start_falls:
          cache: false
  walker3d_lqr_weights_phase_start_falls:
    # that LQR grid at input weights 0.01 and 0.001 (40 jobs)
    cmd: legsim -m "+experiment=[walker3d/lqr,walker3d/phase_start_falls]" design.lqr.R=0.01,0.001 store=results/walker3d_lqr_weights_phase_start_falls/artifacts hydra.sweep.dir=results/walker3d_lqr_weights_phase_start_falls/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_lqr_weights_phase_start_falls:
          cache: false
  walker3d_table2_phase_start_falls_80:
    # the ground-height table on the phase-start-falls walker at 80 generations
    cmd: legsim -m +experiment=walker3d/table2_phase_start_falls design.cmaes.max_generations=80 store=results/walker3d_table2_phase_start_falls_80/artifacts hydra.sweep.dir=results/walker3d_table2_phase_start_falls_80/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_table2_phase_start_falls_80:
          cache: false
  walker3d_table2_phase_start_falls:
    # that table for the study's 300 generations
    cmd: legsim -m +experiment=walker3d/table2_phase_start_falls store=results/walker3d_table2_phase_start_falls/artifacts hydra.sweep.dir=results/walker3d_table2_phase_start_falls/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_table2_phase_start_falls:
          cache: false
  walker3d_fig6_phase_start_falls:
    # the study's Fig. 6 with CMA-ES on that walker: both disturbances, both speeds (20 jobs)
    cmd: legsim -m +experiment=walker3d/fig6_phase_start_falls store=results/walker3d_fig6_phase_start_falls/artifacts hydra.sweep.dir=results/walker3d_fig6_phase_start_falls/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_fig6_phase_start_falls:
          cache: false
  walker3d_table_spring_hip:
    # the study's spring-like-hip table
    cmd: legsim -m +experiment=walker3d/table_spring_hip store=results/walker3d_table_spring_hip/artifacts hydra.sweep.dir=results/walker3d_table_spring_hip/runs
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_table_spring_hip:
          cache: false
  walker3d_figures_phase_start_falls:
    # the study's other figures on the phase-start-falls walker: both step widths with the work per step at 2.9 %
    # of the leg, the bout-length convergence, the reduced-order push-off with three sensor sets
    cmd:
      - legsim -m "+experiment=[walker3d/lqr,walker3d/phase_start_falls]" design.lqr.R=0.01 disturbance=ground_height robot.params.gait=normal "evaluation.energy_magnitudes=[0.0316]" robot.params.target_step_width=0.15,0.20 store=results/walker3d_figures_phase_start_falls/artifacts hydra.sweep.dir=results/walker3d_figures_phase_start_falls/width
      - legsim "+experiment=[walker3d/convergence,walker3d/phase_start_falls]" design.lqr.R=0.01 store=results/walker3d_figures_phase_start_falls/artifacts hydra.run.dir=results/walker3d_figures_phase_start_falls/convergence
      - legsim +experiment=walker3d/reduced_pushoff store=results/walker3d_figures_phase_start_falls/artifacts hydra.run.dir=results/walker3d_figures_phase_start_falls/reduced
      - legsim +experiment=walker3d/reduced_pushoff "controller.sensors=[step_period,ankle_roll_rate]" store=results/walker3d_figures_phase_start_falls/artifacts hydra.run.dir=results/walker3d_figures_phase_start_falls/reduced_period
      - legsim +experiment=walker3d/reduced_pushoff "controller.sensors=[step_period,toe_pitch,ankle_pitch,ankle_roll,toe_pitch_rate,ankle_pitch_rate,ankle_roll_rate]" store=results/walker3d_figures_phase_start_falls/artifacts hydra.run.dir=results/walker3d_figures_phase_start_falls/reduced_local
    deps:
      - conf
      - legsim
      - pipeline
      - plants
      - reports
      - studies
    outs:
      - results/walker3d_figures_phase_start_falls:
          cache: false
