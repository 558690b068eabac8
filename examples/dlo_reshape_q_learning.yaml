# Tabular Q-learning as the grasp policy of the rope pipeline, trained with the paper's protocol
# (200 oracle demonstrations, then 300 autonomous transitions) and compared with SARSA.
name: dlo_reshape_q_learning
seed: 3

simulator:
  plugin: mujoco

perception:
  plugin: threshold

representation:
  plugin: grid_path

policy:
  plugin: q_learning
  params:
    alpha: 0.1
    gamma: 0.5
    epsilon: {start: 0.7, end: 0.1, steps: 300}

release:
  plugin: projection

task:
  plugin: rope_reshape
  params:
    scene:
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 480, height: 300}

train:
  demonstrations: 200
  autonomous: 300
  demonstrator: oracle

evaluate:
  scenarios: 30
  baselines: [sarsa, random, path_order]
