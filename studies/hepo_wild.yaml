# HEPO against H-only under heuristics "in the wild": one task per (environment, designed heuristic).
name: hepo_wild
description: "Heuristics in the wild (HEPO paper, section 2.5): nine designs each for Point Maze PM-A and MountainCarContinuous,\
  \ written as different designers might (dense, staged, sparse-ish, wrong sign, wrong axis, wrong scale), and\
  \ IsaacGym's Ant reward on Brax Ant; HEPO against H-only, 10 seeds each, with Random (learning rate 0) to normalize."
tasks:
- name: PM-A dense
  env: &id001
    name: PointMaze
    map: PM-A
  heuristic:
    name: designed
    design: dense
  hyperparameters: &id002
    total_timesteps: 65536
    eval_every: 8192
    norm_reward: false
- name: PM-A progress
  env: *id001
  heuristic:
    name: designed
    design: progress
  hyperparameters: *id002
- name: PM-A potential
  env: *id001
  heuristic:
    name: designed
    design: potential
  hyperparameters: *id002
- name: PM-A staged
  env: *id001
  heuristic:
    name: designed
    design: staged
  hyperparameters: *id002
- name: PM-A bonus
  env: *id001
  heuristic:
    name: designed
    design: bonus
  hyperparameters: *id002
- name: PM-A speed
  env: *id001
  heuristic:
    name: designed
    design: speed
  hyperparameters: *id002
- name: PM-A wrong_sign
  env: *id001
  heuristic:
    name: designed
    design: wrong_sign
  hyperparameters: *id002
- name: PM-A wrong_axis
  env: *id001
  heuristic:
    name: designed
    design: wrong_axis
  hyperparameters: *id002
- name: PM-A wrong_scale
  env: *id001
  heuristic:
    name: designed
    design: wrong_scale
  hyperparameters: *id002
- name: MountainCar dense
  env: &id003
    name: Gymnax
    id: MountainCarContinuous-v0
  heuristic:
    name: designed
    design: dense
  hyperparameters: &id004
    total_timesteps: 65536
    eval_every: 8192
- name: MountainCar progress
  env: *id003
  heuristic:
    name: designed
    design: progress
  hyperparameters: *id004
- name: MountainCar potential
  env: *id003
  heuristic:
    name: designed
    design: potential
  hyperparameters: *id004
- name: MountainCar staged
  env: *id003
  heuristic:
    name: designed
    design: staged
  hyperparameters: *id004
- name: MountainCar bonus
  env: *id003
  heuristic:
    name: designed
    design: bonus
  hyperparameters: *id004
- name: MountainCar speed
  env: *id003
  heuristic:
    name: designed
    design: speed
  hyperparameters: *id004
- name: MountainCar wrong_sign
  env: *id003
  heuristic:
    name: designed
    design: wrong_sign
  hyperparameters: *id004
- name: MountainCar wrong_axis
  env: *id003
  heuristic:
    name: designed
    design: wrong_axis
  hyperparameters: *id004
- name: MountainCar wrong_scale
  env: *id003
  heuristic:
    name: designed
    design: wrong_scale
  hyperparameters: *id004
- name: Ant progress
  env:
    name: Brax
    id: ant
    max_episode_steps: 200
  heuristic:
    name: designed
    design: progress
  hyperparameters:  # the suite's Ant budget: its references beat Random here (docs/results.md)
    total_timesteps: 65536
    eval_every: 16384
    eval_episodes: 2
    test_episodes: 2
corruption:
  error_rates:
  - 0.0
  no_heuristic_baseline: false
seeds: 10
evaluation:
  episodes: 5
algorithms:
- name: hepo
  label: Random
  hyperparameters:
    method: j_only
    learning_rate: 0.0
    num_envs: 8
    num_steps: 128
    num_minibatches: 4
    update_epochs: 4
- name: hepo
  label: H-only
  hyperparameters:
    method: h_only
    num_envs: 8
    num_steps: 128
    num_minibatches: 4
    update_epochs: 4
- name: hepo
  label: HEPO
  hyperparameters:
    method: hepo
    num_envs: 8
    num_steps: 128
    num_minibatches: 4
    update_epochs: 4
