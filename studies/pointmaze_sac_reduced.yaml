# REDUCED: the SAC half of studies/pointmaze_ppo_sac.yaml cut to what a 2-core CPU trains in about a quarter
# of an hour (2 seeds, e = 0 and 0.3, 20,000 steps instead of 15 seeds, 7 conditions, 100,000 steps).
# A pipeline and direction check, not a tolerance measurement: docs/results.md says so next to its numbers.
name: pointmaze_sac_reduced
description: >
  REDUCED (2 seeds, e = 0 and e = 0.3, 20,000 steps) version of the SAC and SAC-replay part of
  studies/pointmaze_ppo_sac.yaml, for a CPU. The full study is `heurl study run studies/pointmaze_ppo_sac.yaml`.
env:
  name: PointMaze
  map: PM-A
  continuing_task: false
  reward_type: sparse
  max_episode_steps: 500
heuristic:
  name: region
corruption:
  error_rates: [0.0, 0.3]
  no_heuristic_baseline: false
seeds: 2
evaluation:
  every: 5000
  episodes: 15
algorithms:
  - name: sac
    label: SAC
    hyperparameters: {total_timesteps: 20000, buffer_size: 20000, heuristic_at: collect}
  - name: sac
    label: SAC-replay
    hyperparameters: {total_timesteps: 20000, buffer_size: 20000, heuristic_at: replay}
