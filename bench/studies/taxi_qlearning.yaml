# Tabular Q-learning on Gymnasium's Taxi-v4, stepping on the host (bench/estimate_vs_real.py).
name: taxi_qlearning
description: Q-learning on Gymnasium's Taxi-v4 without a heuristic, 8 seeds.
env: {name: gymnasium, id: Taxi-v4, success: terminated}
heuristic: {name: none}
corruption: {error_rates: [0.0], no_heuristic_baseline: false}
seeds: 8
evaluation: {every: 100, episodes: 10}
algorithms:
  - name: qlearning
    label: Q-learning
    hyperparameters: {episodes: 2000, alpha: 0.5, gamma: 0.99, epsilon_start: 0.2, epsilon_end: 0.05}
