# The Frozen Lake half of "Navigating Errors" (errors.md §1.3, §5.3, §5.4, §6-7): tabular Q-learning and
# DQN, the latter with the heuristic term stored at collection (the paper's) and recomputed at replay.
name: frozenlake
description: >
  Q-learning and DQN on FL-A with the edge-path potential, its sign flipped per transition at error
  rates 0.0-0.5, plus a no-heuristic baseline; 15 seeds each, 10,000 episodes, 15 greedy evaluation
  episodes every 1,000. DQN stores the corrupted shaped reward in its replay buffer, as the paper does;
  DQN-replay stores the task reward and redraws the corruption every time a transition is replayed.
env:
  name: FrozenLake
  map: FL-A
  max_episode_steps: 100
  slippery: false
heuristic:
  name: path_potential
  gamma_shape: null          # exact PBRS with each algorithm's gamma; 1.0 is the errors.md ablation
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
  - name: dqn
    label: DQN
    hyperparameters:         # DQNConfig's defaults: CleanRL's dqn.py, epsilon decayed over 10% of the episodes
      episodes: 10000
      heuristic_at: collect
  - name: dqn
    label: DQN-replay
    hyperparameters:
      episodes: 10000
      heuristic_at: replay
