# The genetic tuner of "Navigating Errors" (errors.md §1.1) for PPO on PM-A, as the paper tuned it: sparse
# reward and no heuristic; population 15, 15 generations, 4 elites, 50% multi-point crossover, 10% mutation
# and complements; fitness Eq. 4 = 0.3 mean evaluation return + 0.7 mean test return; then the fittest set
# on 10 fresh seeds. Full size: 245 runs of 204,800 steps (50M steps): 17.6 min on one core of a 2-core
# laptop-class CPU (2026-12-16, docs/results.md), the 15 runs of a generation vmapped in one program.
#   heurl tune studies/tune_ppo_pm_a.yaml --out results/tune_ppo_pm_a
# Every gene is a float, so each generation is one compiled program of 15 vmapped runs. Integer and choice
# genes (num_minibatches: {choices: [16, 32, 64]}) work too, but split a generation into one program per
# combination of their values.
name: tune_ppo_pm_a
description: >
  PPO on PM-A (the Point Maze study's task: sparse reward, episodes end at the goal or after 500 steps),
  trained without a heuristic; the study's fixed settings (204,800 steps, entropy bonus 0.01 as a start,
  no reward normalization) with seven float hyperparameters searched.
env:
  name: PointMaze
  map: PM-A
  continuing_task: false
  reward_type: sparse
  max_episode_steps: 500
condition: no_heuristic      # the paper tunes without a heuristic; or {error_rate: 0.1, ...}
evaluation:
  every: 5000                # steps, as the paper's GA runs
  episodes: 15
algorithm:
  name: ppo
  hyperparameters:           # fixed for every individual; the untuned configuration of the retraining
    total_timesteps: 204800
    ent_coef: 0.01
    norm_reward: false
    test_episodes: 15
space:
  learning_rate: {low: 1.0e-5, high: 1.0e-3, log: true}
  ent_coef: {low: 0.0, high: 0.05}
  gamma: {low: 0.95, high: 0.999}
  gae_lambda: {low: 0.8, high: 0.99}
  clip_coef: {low: 0.1, high: 0.3}
  vf_coef: {low: 0.25, high: 1.0}
  max_grad_norm: {low: 0.3, high: 2.0, log: true}
ga:
  population: 15
  generations: 15
  elites: 4
  crossover_rate: 0.5
  crossover_points: 2
  mutation_rate: 0.1
  complements: 1
  tournament_size: 3
fitness:
  eval_weight: 0.3
  test_weight: 0.7
  measure: task_return       # PM-A's sparse reward: 1 at the goal
  test_protocols: [test_stochastic, test_mean]
retrain:
  seeds: 10
seed: 0
