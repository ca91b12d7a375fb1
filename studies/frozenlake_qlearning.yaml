# The Frozen Lake half of "Navigating Errors" for tabular Q-learning (errors.md §1.3, §5.3, §5.4, §7).
name: frozenlake_qlearning
description: >
  Tabular Q-learning on FL-A with the edge-path potential, its sign flipped per transition at
  error rates 0.0-0.5, plus a no-heuristic baseline; 15 seeds each.
env:
  name: FrozenLake
  map: FL-A
  max_episode_steps: 100
  slippery: false
heuristic:
  name: path_potential
  gamma_shape: null          # exact PBRS with the agent's gamma; 1.0 is the errors.md ablation
  terminal_potential: keep   # the goal keeps Phi = 28, as the paper prints
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: true
seeds: 15
evaluation:
  every: 1000                # episodes
  episodes: 15
algorithms:
  - name: qlearning
    label: Q-learning
    hyperparameters:
      alpha: 0.02
      gamma: 0.99
      epsilon_start: 0.1
      epsilon_end: 0.1
      episodes: 10000
