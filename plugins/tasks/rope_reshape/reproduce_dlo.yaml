# `manipipe reproduce dlo`: the DLO reshaping paper's evaluation (Sec. V-E, V-F, VI) as an ablation over the
# policies x 3 seeds: the learners trained with its protocol (the TorchRL DQN and tabular Q-learning) and the
# fixed baselines (random, random_free_point, path_order, the oracle), which are not trained (`train: null`
# in their cells); every cell of one seed is evaluated on the same scenarios (evaluate.seed), each cell its
# own policy alone; both protocols (the paper's 30 targets from new initial shapes, and held-out poses);
# success after 200 and 350 transitions for the budget curve. `--simulator` sets simulator.plugin and
# `--quick` shrinks every budget (a smoke run of minutes).
name: reproduce_dlo
seed: 7
description: >
  TorchRL DQN grasp policy (5-conv CNN with batch norm, double DQN, soft target updates, rank-based
  prioritized replay) trained with the paper's two-phase protocol on MuJoCo, evaluated on 30
  held-out scenarios against random, random_free_point, path_order, oracle and q_learning.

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

evaluate:
  # paper: the 30 training targets as trained on, from new initial shapes (as the paper's 30 scenarios);
  # held_out: new target poses never trained on (the first protocol is the report's main one).
  protocol: [paper, held_out]
  scenarios: 30
  seed: 10000
  max_steps: 18
  milestones: [12, 18]
  figures: 6
  baselines: []  # every policy is a cell of its own (below): the same scenarios per seed

ablate:
  mode: grid  # policies x train sections, less the exclusions: the learners trained, the baselines not
  axes:
    - path: policy
      labels: [dqn, q_learning, random, random_free_point, path_order, oracle]
      values:
        - plugin: dqn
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
        - plugin: q_learning
          params:
            alpha: 0.1
            gamma: 0.5
            epsilon: {start: 0.7, end: 0.1, steps: 300}
        - plugin: random
        - plugin: random_free_point
        - plugin: path_order
        - plugin: oracle
    - path: train  # the learners' cells: the paper's two-phase protocol; the baselines': none
      labels: [trained, untrained]
      values:
        - demonstrations: 200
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
          evaluate_at: [200, 350]
        - null
  exclude:
    - {policy: dqn, train: untrained}
    - {policy: q_learning, train: untrained}
    - {policy: random, train: trained}
    - {policy: random_free_point, train: trained}
    - {policy: path_order, train: trained}
    - {policy: oracle, train: trained}
  seeds: [7, 8, 9]
