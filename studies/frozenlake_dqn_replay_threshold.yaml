# REDUCED: DQN-replay of studies/frozenlake.yaml at the error rates around DQN's threshold only
# (e = 0.1, 0.2), 15 seeds, the full 10,000 episodes. Its runs are the full study's DQN-replay runs at
# those error rates (same run ids); what a 2-core CPU could add in the time it had, next to the full DQN.
name: frozenlake_dqn_replay_threshold
description: >
  REDUCED: DQN with heuristic_at replay on FL-A at e = 0.1 and 0.2 only (15 seeds, 10,000 episodes), to
  compare with DQN at the error rates where its tolerance ends. The full comparison is
  `heurl study run studies/frozenlake.yaml --out DIR`.
env:
  name: FrozenLake
  map: FL-A
  max_episode_steps: 100
  slippery: false
heuristic:
  name: path_potential
  gamma_shape: null
  terminal_potential: keep
corruption:
  error_rates: [0.1, 0.2]
  no_heuristic_baseline: false
seeds: 15
evaluation:
  every: 1000
  episodes: 15
algorithms:
  - name: dqn
    label: DQN-replay
    hyperparameters:
      episodes: 10000
      heuristic_at: replay
