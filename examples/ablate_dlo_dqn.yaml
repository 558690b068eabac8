# An ablation of the DLO paper's DQN (issue 16): double DQN on/off x the replay (rank-based prioritized, as the
# paper, or uniform) x avoid_repeats (no action repeated in an unchanged state) at the paper's budget, 3 seeds
# (8 cells x 3 seeds = 24 runs of examples/dlo_reshape_dqn.yaml's protocol, about 25 minutes each on one core).
# The demonstrations do not depend on the learner: record them once per seed and replay them into every cell:
#   .venv/bin/manipipe ablate examples/ablate_dlo_dqn.yaml --out runs --demonstrations runs/demonstrations
name: ablate_dlo_dqn
seed: 7
description: >
  TorchRL DQN on MuJoCo with the paper's two-phase protocol; double DQN x replay x avoid_repeats x 3 seeds,
  evaluated on the paper's and held-out scenarios beside random_free_point.

simulator:
  plugin: mujoco

perception:
  plugin: threshold
  params: {method: otsu, polarity: dark}

representation:
  plugin: grid_path
  params: {rows: 10, cols: 16, grid_threshold: 0.1}

policy:
  plugin: dqn
  params:
    encoding: one_hot
    conv_layers: 5
    channels: 32
    batch_norm: true
    learning_rate: 1.0e-4
    gamma: 0.5
    batch_size: 132
    replay: rank
    priority_alpha: 0.7
    double_dqn: true
    target_update: soft
    tau: 0.01
    epsilon: {start: 0.7, end: 0.1, steps: 500}
    valid_actions_only: true
    device: cpu
    threads: 1

release:
  plugin: projection

task:
  plugin: rope_reshape
  params:
    library_size: 30
    success_threshold: 0.9
    max_steps: 18
    scene:
      kind: rope_on_table
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 960, height: 600, fovy_deg: 34.7, distance: 0.8}
      appearance: {table: plain}

train:
  demonstrations: 200
  autonomous: 300
  demonstrator: oracle
  targets: 30
  change_target_every: 15
  threshold_start: 0.5
  threshold_end: 0.8
  threshold_step: 0.1
  threshold_every: 50
  updates_per_transition: 4
  checkpoint_every: 50

evaluate:
  protocol: [paper, held_out]
  scenarios: 30
  seed: 10000
  max_steps: 18
  milestones: [12, 18]
  figures: 0
  baselines: [random_free_point]

ablate:
  axes:
    - {path: policy.params.double_dqn, values: [true, false]}
    - {path: policy.params.replay, values: [rank, uniform]}
    - {path: policy.params.avoid_repeats, values: [false, true]}
  seeds: [7, 8, 9]
