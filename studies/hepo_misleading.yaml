# Beyond both papers: does HEPO's constraint J(pi) >= J(pi_H) raise the tolerance to misleading
# heuristics? The heuristic term's sign is flipped per transition with probability e (errors.md §5.4).
name: hepo_misleading
description: >
  HEPO, PBRS, J+H and H-only on Frozen Lake FL-A (edge-path potential) and Point Maze PM-A (region
  heuristic) at error rates 0.0-0.5; 10 seeds each. The tolerance table reads the evaluation success.
tasks:
  - name: FL-A
    env: {name: FrozenLake, map: FL-A, max_episode_steps: 100}
    heuristic: {name: path_potential}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192}
  - name: PM-A
    env: {name: PointMaze, map: PM-A}
    heuristic: {name: region}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192, norm_reward: false}
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: false
seeds: 10
evaluation:
  episodes: 5
algorithms:
  - {name: hepo, label: H-only, hyperparameters: {method: h_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: J+H, hyperparameters: {method: j_plus_h, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: PBRS, hyperparameters: {method: pbrs, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: HEPO, hyperparameters: {method: hepo, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
