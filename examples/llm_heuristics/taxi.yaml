# Language-model heuristics for Gymnasium's Taxi-v4 (stepping on the host), placed on the tolerance
# curves of the study's own heuristic (taxi/correct.py: minus the steps left, around the walls) and
# then trained (docs/assess.md). Each file in taxi/ names its mistake in its first comment; the
# correct one is the study's own, so the list assesses it once more with gamma_shape 1.
#   heurl heuristic assess examples/llm_heuristics/taxi.yaml                  # measures only, ~10 s
#   heurl study run examples/llm_heuristics/taxi.yaml --out results/llm_taxi  # 180 runs
#   heurl heuristic assess examples/llm_heuristics/taxi.yaml --out results/llm_taxi
#   heurl study report results/llm_taxi
# Size: 3 algorithms x (6 error rates + no heuristic + 8 heuristics) x 4 seeds = 180 runs, episodes cut
# to 100 steps; Q-learning 2,000 episodes, DQN and DQN-replay 400. Taxi steps on the host, one Python
# call per step of a compiled batch (every episode is a fixed-length scan), and DQN's runs take turns on
# a CPU: DQN is the slow part (estimate in docs/assess.md). Whether 400 episodes teach DQN Taxi at all
# is untested: check the no-heuristic and e = 0 rows first.
name: llm_heuristics_taxi
description: >
  Eight heuristics for Taxi-v4 written the way a language model writes them, each with a typical
  mistake, placed by their disagreement with the optimal values on the tolerance curves of Q-learning,
  DQN and DQN-replay under the correct heuristic's sign flips, then trained to check the prediction.
env:
  name: gymnasium
  id: Taxi-v4
  max_episode_steps: 100
  success: terminated
heuristic:
  name: python
  file: taxi/correct.py
  function: potential
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: true
seeds: 4
evaluation:
  every: 100
  episodes: 10
algorithms:
  - name: qlearning
    label: Q-learning
    hyperparameters: {alpha: 0.1, gamma: 0.99, epsilon_start: 0.1, epsilon_end: 0.1, episodes: 2000}
  - name: dqn
    label: DQN
    hyperparameters: {episodes: 400, exploration_fraction: 0.3, learning_starts: 2000, heuristic_at: collect}
  - name: dqn
    label: DQN-replay
    hyperparameters: {episodes: 400, exploration_fraction: 0.3, learning_starts: 2000, heuristic_at: replay}
assess:
  reference: {name: optimal, gamma: 0.99}
  heuristics:
    - {label: "correct, gamma_shape 1", heuristic: {name: python, file: taxi/correct.py, function: potential, gamma_shape: 1.0}}
    - {label: "ignores walls", heuristic: {name: python, file: taxi/ignores_walls.py, function: potential}}
    - {label: "euclidean", heuristic: {name: python, file: taxi/euclidean.py, function: potential}}
    - {label: "wrong goal", heuristic: {name: python, file: taxi/wrong_goal.py, function: potential}}
    - {label: "row/col swap", heuristic: {name: python, file: taxi/row_col_swap.py, function: potential}}
    - {label: "wrong decoding", heuristic: {name: python, file: taxi/wrong_decoding.py, function: potential}}
    - {label: "sign error", heuristic: {name: python, file: taxi/sign_error.py, function: potential}}
    - {label: "pick-up bonus", heuristic: {name: python, file: taxi/pickup_bonus.py, function: reward, kind: reward}}
