# REDUCED, a first measurement of SAC's half of Table 1 that fits a 2-core CPU (issue 22): SAC and SAC-replay
# on PM-A with the region heuristic, no heuristic and e = 0-0.4 (the paper's thresholds for SAC, unstable
# > 0.2 and untenable < 0.3, lie inside), at 60,000 steps, instead of 15 seeds, 7 conditions and 100,000
# steps (studies/pointmaze_ppo_sac.yaml, the full study: a GPU job, docs/scale.md). The budget is the
# slow-tier learnability test's (at least 1 of 3 seeds learns PM-A without a heuristic at 60,000 steps):
# the probe meant to set it (bench/sac_pm_a_probe.py) gave no number on the loaded CPU (docs/results.md),
# so the no-heuristic cells here say whether SAC learns on most seeds; raise the budget if it does not.
# Size: 60 runs, 3.6M steps. Time goes to SAC's gradient update, ~100% of a step's CPU
# (bench/sac_pm_a_probe.py: 8.5-9.2 ms of one core per learning step, 2026-12-20, at load 11-18; acting,
# the environment, the buffer and the evaluations are under 0.5%), so a run is ~55,000 x 9 ms = ~8 min of
# one core and the study ~8 core-hours. chunk_runs: 15 splits each label's runs over the 2 cores; with
# one 30-run chunk per label (the default), SAC alone ran on one core, ~4 h. On an idle 2-core CPU:
#   --only SAC (30 runs: no heuristic and e = 0-0.4, 5 seeds): about 2.0 h   <- the part that fits 2 hours
#   the whole study (SAC and SAC-replay, 60 runs):             about 4.1 h   (SAC-replay: a second 2-h part)
# (`heurl study check` says 3.0 h for the whole study at load 12-15: too low, its work model counts an
# evaluation step as a training step, which SAC's are not; docs/results.md.)
# The store resumes, so it may be run in parts: `--only SAC` first, then SAC-replay.
#   heurl study run studies/pointmaze_sac_small.yaml --out results/pointmaze_sac_small --only SAC
#   heurl study run studies/pointmaze_sac_small.yaml --out results/pointmaze_sac_small
#   heurl study report results/pointmaze_sac_small
name: pointmaze_sac_small
description: >
  REDUCED (5 seeds, no heuristic and e = 0-0.4, 60,000 steps) version of the SAC and SAC-replay part of
  studies/pointmaze_ppo_sac.yaml, for a CPU: a first measurement of SAC's tolerance on PM-A, not the
  paper's 15-seed study. The full study is `heurl study run studies/pointmaze_ppo_sac.yaml --only SAC SAC-replay`.
env:
  name: PointMaze
  map: PM-A
  continuing_task: false
  reward_type: sparse
  max_episode_steps: 500
heuristic:
  name: region
corruption:
  error_rates: [0.0, 0.1, 0.2, 0.3, 0.4]
  no_heuristic_baseline: true
seeds: 5                     # as many as fit in about 2 hours of the 2-core CPU; more: raise it and rerun
execution:
  chunk_runs: 15               # each label's 30 runs in 2 chunks, one per core: `--only SAC` uses both
evaluation:
  every: 5000
  episodes: 15
algorithms:
  - name: sac
    label: SAC
    hyperparameters: {total_timesteps: 60000, buffer_size: 60000, heuristic_at: collect}
  - name: sac
    label: SAC-replay
    hyperparameters: {total_timesteps: 60000, buffer_size: 60000, heuristic_at: replay}
