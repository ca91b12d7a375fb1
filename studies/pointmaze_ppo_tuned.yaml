# PPO's half of the Point Maze tolerance study (studies/pointmaze_ppo_sac.yaml: same task, heuristic, error
# rates, 15 seeds and evaluations) with the hyperparameters that the paper's GA chose for it on PM-A without
# a heuristic (errors.md §1.1):
#   heurl tune studies/tune_ppo_pm_a.yaml --out results/tune_ppo_pm_a   # fittest: generation 5, individual 3
#   heurl study run studies/pointmaze_ppo_tuned.yaml --out results/pointmaze_ppo_tuned
# "PPO" is pointmaze_ppo_sac's untuned PPO (the same config and seeds, so the same bits), beside it so that
# the report's threshold comparison can say how sure the move is.
name: pointmaze_ppo_tuned
description: >
  PPO with the GA's fittest set on PM-A (7x7, start top-left, goal bottom-right, sparse reward, episodes
  end at the goal or after 500 steps) with the region heuristic of errors.md §5.5, its sign flipped per
  transition at error rates 0.0-0.5, plus a no-heuristic baseline; 15 seeds; 15 mean-action evaluation
  episodes every 5,000 steps, then 15 stochastic and 15 mean-action test episodes.
env:
  name: PointMaze
  map: PM-A
  continuing_task: false
  reward_type: sparse
  max_episode_steps: 500
heuristic:
  name: region
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: true
seeds: 15
evaluation:
  every: 5000                # steps
  episodes: 15
algorithms:
  - name: ppo
    label: PPO               # pointmaze_ppo_sac's PPO, the same runs bit for bit, so that one report compares both
    hyperparameters:
      total_timesteps: 204800
      ent_coef: 0.01
      norm_reward: false
  - name: ppo
    label: PPO-tuned
    hyperparameters:         # the study's fixed settings, then the GA's seven genes as it printed them
      total_timesteps: 204800
      norm_reward: false
      learning_rate: 0.0008626852643381273
      ent_coef: 0.0007353152482684644
      gamma: 0.9923183644220332
      gae_lambda: 0.9864270576126054
      clip_coef: 0.2914420359221927
      vf_coef: 0.9728911174027033
      max_grad_norm: 1.8987974338844522
