# The smallest ablation that runs real engines: the conveyor application on MuJoCo with the IK arm, Q-learning
# against SARSA after 4 training transitions, 2 evaluation scenarios beside a random baseline, 2 seeds
# (4 runs of about 7 s each here). Its numbers mean nothing; tests/test_ablation_sweep.py sweeps it on every
# executor, benchmarks/ablation_scaling.py widens it to 8 cells.
#   .venv/bin/manipipe ablate examples/ablate_conveyor_smoke.yaml --out runs --workers 2
name: ablate_conveyor_smoke
seed: 11
simulator: {plugin: mujoco}
perception: {plugin: proximity}
representation: {plugin: phase_tuple}
policy:
  plugin: q_learning
  params: {alpha: 0.5, gamma: 0.9, epsilon: {start: 0.5, end: 0.02, steps: 10}, explore_valid_only: true}
release: {plugin: bin}
planner: {plugin: ik}
task:
  plugin: conveyor_pick_place
  params: {shapes: [cuboid], speeds: [medium], alignments: [center], reward: paper}
train: {demonstrations: 0, autonomous: 4, demonstrator: random, change_target_every: 3, threshold_start: 1.0,
        threshold_end: 1.0, threshold_step: 0.0}
evaluate: {scenarios: 2, max_steps: 2, milestones: [1, 2], figures: 0, baselines: [random]}
ablate:
  axes:
    - {path: policy.plugin, values: [q_learning, sarsa]}
  seeds: [1, 2]
