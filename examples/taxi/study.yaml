# Gymnasium's Taxi (not a heurl task) with a hand-written potential (taxi_heuristic.py):
#   heurl study check examples/taxi/study.yaml
#   heurl study run examples/taxi/study.yaml --out results/taxi
#   heurl study report results/taxi
name: taxi
description: How far does Q-learning tolerate a wall-blind distance potential on Gymnasium's Taxi?
env:
  name: gymnasium
  id: Taxi-v4              # stepped on the host; its own time limit of 200 steps
  success: terminated      # Taxi ends only when the passenger is dropped at the destination
heuristic:
  name: python
  file: taxi_heuristic.py  # relative to this file
  function: potential
  scale: 0.5               # half the potential, without editing the file
corruption:
  error_rates: [0.0, 0.2, 0.4]
algorithms:
  - name: qlearning
    label: Q-learning
    hyperparameters: {episodes: 2000, eval_every: 200, eval_episodes: 5, alpha: 0.5,
                      epsilon_start: 0.1, epsilon_end: 0.1}
seeds: 3
