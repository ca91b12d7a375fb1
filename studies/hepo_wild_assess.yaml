# hepo_wild's designed heuristics "in the wild" placed on tolerance curves with a learned reference
# (docs/assess.md): Point Maze and Mountain Car have no transition model, so "right" is the value of the
# no-heuristic PPO runs this study trains (their best checkpoints' critics), and each design's
# disagreement with it puts the design on the curves of the study's own heuristic (the potential
# design) under sign flips. The designs are then trained as extra conditions, for predicted beside
# measured success.
#   heurl study check studies/hepo_wild_assess.yaml
#   heurl study run studies/hepo_wild_assess.yaml --out results/hepo_wild_assess
#   heurl heuristic assess studies/hepo_wild_assess.yaml --out results/hepo_wild_assess
#   heurl study report results/hepo_wild_assess
# Size: 2 tasks x 3 algorithms x (6 error rates + no heuristic + 8 designs) x 5 seeds = 450 runs of
# hepo_wild's budget (65,536 steps); not run yet.
name: hepo_wild_assess
description: >
  The designed heuristics of hepo_wild (HEPO paper, section 2.5) on PM-A and MountainCarContinuous,
  placed by their disagreement with the value learned by PPO without heuristic on the tolerance curves
  of PPO, H-only and HEPO under sign flips of the potential design, then trained to check the prediction.
tasks:
- name: PM-A
  env: {name: PointMaze, map: PM-A}
  heuristic: {name: designed, design: potential}
  hyperparameters: {total_timesteps: 65536, eval_every: 8192, norm_reward: false}
- name: MountainCar
  env: {name: Gymnax, id: MountainCarContinuous-v0}
  heuristic: {name: designed, design: potential}
  hyperparameters: {total_timesteps: 65536, eval_every: 8192}
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  no_heuristic_baseline: true
seeds: 5
evaluation:
  episodes: 5
algorithms:
- name: ppo
  label: PPO
  # the reference's critics must be in the reward's units: norm_reward divides the reward by a running
  # return scale that the stored policy does not keep (docs/assess.md). PM-A turns it off for every
  # algorithm already; this turns it off for PPO on Mountain Car (its 75 runs only; the others keep theirs)
  hyperparameters: {num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4, norm_reward: false}
- name: hepo
  label: H-only
  hyperparameters: {method: h_only, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}
- name: hepo
  label: HEPO
  hyperparameters: {method: hepo, num_envs: 8, num_steps: 128, num_minibatches: 4, update_epochs: 4}
assess:
  reference: {name: learned, from: PPO}   # the PPO runs without heuristic, one value function per seed
  heuristics:
  - {label: dense, heuristic: {name: designed, design: dense}}
  - {label: progress, heuristic: {name: designed, design: progress}}
  - {label: staged, heuristic: {name: designed, design: staged}}
  - {label: bonus, heuristic: {name: designed, design: bonus}}
  - {label: speed, heuristic: {name: designed, design: speed}}
  - {label: wrong_sign, heuristic: {name: designed, design: wrong_sign}}
  - {label: wrong_axis, heuristic: {name: designed, design: wrong_axis}}
  - {label: wrong_scale, heuristic: {name: designed, design: wrong_scale}}
