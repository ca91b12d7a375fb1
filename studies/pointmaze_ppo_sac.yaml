# The Point Maze half of "Navigating Errors" (errors.md §1.4, §3, §4, §5.5): PPO and SAC on PM-A with the
# region heuristic, its sign flipped per transition at error rates 0.0-0.5, plus a no-heuristic baseline.
# Full size: 7 conditions x 15 seeds x 3 algorithms. PPO's 105 runs take ~15 min on a 2-core CPU; SAC is
# bound by its 256x256 updates, so its 210 runs need a GPU or a day of CPU (docs/results.md gives the cost
# and the reduced run made here: `heurl study run studies/pointmaze_ppo_sac.yaml --only PPO` and a
# reduced SAC).
name: pointmaze_ppo_sac
description: >
  PPO, SAC and SAC-replay on PM-A (7x7, start top-left, goal bottom-right, sparse reward, episodes end
  at the goal or after 500 steps) with the region heuristic of errors.md §5.5 (Gehring-discounted
  distance along the L-shaped desired region, -1 outside it, 0 when not moving); 15 seeds; 15
  mean-action evaluation episodes every 5,000 steps, then 15 stochastic and 15 mean-action test episodes.
env:
  name: PointMaze
  map: PM-A
  continuing_task: false
  reward_type: sparse
  max_episode_steps: 500     # the L route needs ~160 steps at top speed; 300 (the v3 default) leaves PPO little slack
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
    label: PPO
    hyperparameters:         # CleanRL's ppo_continuous_action.py defaults, except:
      total_timesteps: 204800
      ent_coef: 0.01         # a little entropy keeps the Gaussian exploring until the sparse goal is found
      norm_reward: false     # NormalizeReward's never-forgetting std shrinks the goal reward to noise (docs/studies.md)
  - name: sac
    label: SAC
    hyperparameters:         # CleanRL's sac_continuous_action.py defaults
      total_timesteps: 100000
      heuristic_at: collect
  - name: sac
    label: SAC-replay
    hyperparameters:
      total_timesteps: 100000
      heuristic_at: replay
