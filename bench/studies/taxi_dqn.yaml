# DQN on Gymnasium's Taxi-v4, stepping on the host (bench/estimate_vs_real.py, bench/dqn_vs_sb3.py).
name: taxi_dqn
description: DQN on Gymnasium's Taxi-v4 without a heuristic, 4 seeds.
env: {name: gymnasium, id: Taxi-v4, success: terminated}
heuristic: {name: none}
corruption: {error_rates: [0.0], no_heuristic_baseline: false}
seeds: 4
evaluation: {every: 50, episodes: 5}
algorithms:
  - name: dqn
    label: DQN
    hyperparameters: {episodes: 200, learning_starts: 1000, exploration_fraction: 0.5}
