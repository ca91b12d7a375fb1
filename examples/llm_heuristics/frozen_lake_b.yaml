# Language-model heuristics for FL-B (Frozen Lake with 22 holes), placed on the tolerance curves of
# the study's own edge-path potential and then trained (docs/assess.md). Each file in frozen_lake_b/
# names its mistake in its first comment.
#   heurl heuristic assess examples/llm_heuristics/frozen_lake_b.yaml                  # measures only, ~10 s
#   heurl study run examples/llm_heuristics/frozen_lake_b.yaml --out results/llm_fl_b  # 360 runs
#   heurl heuristic assess examples/llm_heuristics/frozen_lake_b.yaml --out results/llm_fl_b
#   heurl study report results/llm_fl_b
# Size: 3 algorithms x (6 error rates + no heuristic + 8 heuristics) x 8 seeds = 360 runs; Q-learning
# 10,000 episodes, DQN and DQN-replay 3,000 (fewer than studies/frozenlake.yaml's 10,000, so the
# whole study fits a 2-core machine: estimated ~1 min of Q-learning and ~15 min of DQN).
name: llm_heuristics_fl_b
description: >
  Eight heuristics for FL-B written the way a language model writes them, each with a typical mistake,
  placed by their disagreement with the optimal values on the tolerance curves of Q-learning, DQN and
  DQN-replay under the edge-path potential's sign flips, then trained to check the prediction.
env:
  name: FrozenLake
  map: FL-B
  max_episode_steps: 100
  slippery: false
heuristic:
  name: path_potential
  gamma_shape: null
  terminal_potential: keep
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: true
seeds: 8
evaluation:
  every: 500
  episodes: 10
algorithms:
  - name: qlearning
    label: Q-learning
    hyperparameters: {alpha: 0.02, gamma: 0.99, epsilon_start: 0.1, epsilon_end: 0.1, episodes: 10000}
  - name: dqn
    label: DQN
    hyperparameters: {episodes: 3000, exploration_fraction: 0.2, heuristic_at: collect}
  - name: dqn
    label: DQN-replay
    hyperparameters: {episodes: 3000, exploration_fraction: 0.2, heuristic_at: replay}
assess:
  reference: {name: optimal, gamma: 0.99}
  heuristics:
    - {label: "correct", heuristic: {name: python, file: frozen_lake_b/correct.py, function: potential}}
    - {label: "ignores holes", heuristic: {name: python, file: frozen_lake_b/ignores_holes.py, function: potential}}
    - {label: "euclidean", heuristic: {name: python, file: frozen_lake_b/euclidean.py, function: potential}}
    - {label: "wrong goal", heuristic: {name: python, file: frozen_lake_b/wrong_goal.py, function: potential}}
    - {label: "row/col swap", heuristic: {name: python, file: frozen_lake_b/row_col_swap.py, function: potential}}
    - {label: "wrong decoding", heuristic: {name: python, file: frozen_lake_b/wrong_decoding.py, function: potential}}
    - {label: "sign error", heuristic: {name: python, file: frozen_lake_b/sign_error.py, function: potential}}
    - {label: "centre bonus", heuristic: {name: python, file: frozen_lake_b/subgoal_bonus.py, function: reward, kind: reward}}
