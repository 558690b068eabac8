# An ablation of the rope pipeline's perception (issue 16): the oracle reshapes the rope as it perceives it,
# with the simulator's own percept, Otsu thresholding or Ariadne on the shipped RopeNet (learning from its own
# grasps which cable is the rope, or not: feedback none), on the cluttered and the hard table, 3 seeds each
# (8 cells x 3 seeds = 24 ordinary runs under one ablation directory).
# Success is judged on the simulator's rope (success_on: ground_truth): what perception gets wrong, the
# oracle pays for. Its size fits a session: 2 held-out scenarios of at most 6 steps per run, the oracle
# without its second-move search (24 runs, about 30 min on one core here); the README's table is this
# example as shipped. The paper-sized sweep (6 scenarios of 18 steps; hours here, since thresholding on the
# hard table perceives a grid full of "rope" and every step is a plateau for the oracle):
#   -o evaluate.scenarios=6 -o task.params.max_steps=18 -o evaluate.max_steps=18 -o 'evaluate.milestones=[12,18]'
#   -o policy.params.plateau_branches=3
#   .venv/bin/manipipe ablate examples/ablate_dlo_perception.yaml --out runs             # a process per core
#   .venv/bin/manipipe ablate examples/ablate_dlo_perception.yaml --out runs --executor ray --address auto
# A killed sweep continues with --resume ABLATION_DIR (printed first); only missing and failed runs rerun.
name: ablate_dlo_perception
seed: 7
description: >
  Oracle grasp policy with projection release on MuJoCo; perception (ground truth, thresholding,
  Ariadne on the learned mask and end points, with and without learning from its grasps) x table
  appearance (cluttered, hard) x 3 seeds, evaluated on 2 held-out scenarios of at most 6 steps each.

simulator:
  plugin: mujoco

perception:
  plugin: ground_truth

representation:
  plugin: grid_path
  params: {rows: 10, cols: 16, grid_threshold: 0.1}

policy:
  plugin: oracle
  # At most 12 candidate grasps simulated per step (the best by the drag model): a percept that fills the
  # grid (thresholding on the hard table) would otherwise have the oracle simulate every cell, minutes a step;
  # the rope itself covers about 10 cells, so with the true percept the cap changes little.
  params: {candidates: 12, plateau_branches: 0}

release:
  plugin: projection

task:
  plugin: rope_reshape
  params:
    library_size: 30
    success_threshold: 0.9
    success_on: ground_truth
    max_steps: 6
    scene:
      kind: rope_on_table
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 960, height: 600, fovy_deg: 34.7, distance: 0.8}
      appearance: {table: cluttered, distractors: 6, cables: 3}

evaluate:
  scenarios: 2
  seed: 10000
  max_steps: 6
  milestones: [6]
  figures: 0

ablate:
  axes:
    - path: perception
      values:
        - {plugin: ground_truth}
        - {plugin: threshold, params: {method: otsu, polarity: dark}}
        - {plugin: ariadne, params: {mask: learned, endpoints: detector, bands: 3}}
        - {plugin: ariadne, params: {mask: learned, endpoints: detector, bands: 3, feedback: none}}
    - path: task.params.scene.appearance.table
      values: [cluttered, hard]
  seeds: [7, 8, 9]
