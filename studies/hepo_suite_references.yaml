# Do the suite's references learn? Random, J-only and H-only of studies/hepo_suite.yaml on the two tasks
# whose H changed (PM-A, Ant), 3 seeds: the normalized score needs J-only and H-only above Random by
# analysis.suite_min_gap on every task. `--scale F` checks other budgets.
name: hepo_suite_references
description: >
  The references of hepo_suite (Random: learning rate 0; J-only; H-only) on PM-A with the designed
  progress heuristic and Brax Ant with IsaacGym's Ant reward as H; 3 seeds, the suite's budgets.
tasks:
  - name: PM-A
    env: {name: PointMaze, map: PM-A}
    heuristic: {name: designed, design: progress}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192, norm_reward: false}
  - name: Ant
    env: {name: Brax, id: ant, max_episode_steps: 200}
    heuristic: {name: designed, design: progress}
    hyperparameters: {total_timesteps: 65536, eval_every: 16384, eval_episodes: 2, test_episodes: 2}  # measured: J-only and H-only beat Random here, not at 16384
corruption:
  error_rates: [0.0]
  no_heuristic_baseline: false
seeds: 3
evaluation:
  episodes: 5
execution:
  workers: 1
algorithms:
  - {name: hepo, label: Random, hyperparameters: {method: j_only, learning_rate: 0.0, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: J-only, hyperparameters: {method: j_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: H-only, hyperparameters: {method: h_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
