# HEPO and its baselines on the task suite of issue 5 (shared/research/hepo.md): every task exposes
# the task reward J (the environment's) and a heuristic reward H (the heuristic term) separately.
# Budgets fit a 2-core CPU; `heurl study run studies/hepo_suite.yaml --out DIR --scale 10` multiplies
# every budget (and the evaluation interval) for bigger machines.
name: hepo_suite
description: >
  HEPO, HEPO+PBRS, EIPO, J-only, H-only, J+H, PBRS and HuRL (one PPO trainer, `hepo` with a method)
  on Frozen Lake FL-A, Point Maze PM-A, MountainCarContinuous, Acrobot, Brax Ant and FL-ledge (a Frozen
  Lake map where J+H does worse than H-only); 10 seeds each.
  "Random" (learning rate 0: the initial policy) and H-only anchor the normalized score.
tasks:
  - name: FL-A
    env: {name: FrozenLake, map: FL-A, max_episode_steps: 100}
    heuristic: {name: path_potential}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192}
  - name: PM-A
    env: {name: PointMaze, map: PM-A}
    heuristic: {name: designed, design: progress}  # H carries progress to the goal (the region term pays for standing still)
    hyperparameters: {total_timesteps: 65536, eval_every: 8192, norm_reward: false}
  - name: MountainCarContinuous
    env: {name: Gymnax, id: MountainCarContinuous-v0}
    heuristic: {name: mountain_car_energy}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192}
  - name: Acrobot
    env: {name: Gymnax, id: Acrobot-v1}
    heuristic: {name: acrobot_height}
    hyperparameters: {total_timesteps: 65536, eval_every: 8192}
  - name: Ant
    env: {name: Brax, id: ant, max_episode_steps: 200}
    heuristic: {name: designed, design: progress}  # IsaacGym's Ant reward, HEPO's H for Ant
    # HuRL's h = x / dt (the potential of progress's forward term) is the task return gathered since the
    # start, already in the return's range; Ant's return has no known range for hurl_h_scale: return_range
    hyperparameters: {total_timesteps: 65536, eval_every: 16384, eval_episodes: 2, test_episodes: 2,  # measured: J-only and H-only beat Random here, not at 16384
                      hurl_h_scale: 1.0}
  # Where J+H does worse than H-only (issue 22): a ledge of holes beside the route, a cost of 0.1 per step
  # and 2 at the goal (the goal is worth 1.1, a hole 0). J's own gradient leads into the first hole (it
  # ends the costs); H, a potential rising along the route, leads to the goal. Probe (3 seeds, 16,384
  # steps): greedy evaluation H-only 1.1, J+H 0, HEPO 0 on every seed; training return H-only -0.64, J+H 0.
  - name: FL-ledge
    env: {name: FrozenLake, desc: [SFFFF, HHHHF, GFFFF], max_episode_steps: 50,
          reward_schedule: [2.0, 0.0, -0.1]}
    heuristic: {name: potential_table, values: [[1, 2, 3, 4, 5], [0, 0, 0, 0, 6], [11, 10, 9, 8, 7]]}
    hyperparameters: {total_timesteps: 16384, eval_every: 4096}
corruption:
  error_rates: [0.0]
  no_heuristic_baseline: false
seeds: 10
evaluation:
  episodes: 5
algorithms:
  - {name: hepo, label: Random, hyperparameters: {method: j_only, learning_rate: 0.0, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: J-only, hyperparameters: {method: j_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: H-only, hyperparameters: {method: h_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: J+H, hyperparameters: {method: j_plus_h, heuristic_weight: 1.0, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: PBRS, hyperparameters: {method: pbrs, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: HuRL, hyperparameters: {method: hurl, hurl_lambda: 0.9, hurl_schedule: tanh, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: EIPO, hyperparameters: {method: eipo, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: HEPO, hyperparameters: {method: hepo, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
  - {name: hepo, label: HEPO+PBRS, hyperparameters: {method: hepo_pbrs, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}}
