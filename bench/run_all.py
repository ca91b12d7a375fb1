"""`make bench`: every benchmark, one after another, each writing its JSON under --out.

The peers (Stable-Baselines3, PyTorch, Gymnasium-Robotics) come from the `bench` and `test` extras.
docs/benchmarks.md reports the ratios these files hold, with the command of each.
"""

import argparse
import subprocess
import sys
from pathlib import Path

BENCHMARKS = [
    "frozenlake_qlearning.py",  # issue 2: the full Q-learning study vs Gymnasium + a numpy table
    "dqn_vs_sb3.py",  # issue 3: DQN, N runs at once vs SB3 DQN one after another; scaling in N
    "pointmaze_env.py",  # issue 4: Point Maze steps/s vs Gymnasium-Robotics and mujoco.rollout
    "ppo_vs_sb3.py",  # issue 4: PPO, 90 runs at once vs SB3 PPO
    "sac_vs_sb3.py",  # issue 4: SAC vs SB3 SAC and the matmul bound
    "hepo_cost.py",  # issue 5: HEPO's cost per step relative to PPO
]

if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="bench/out")
    parser.add_argument("--only", nargs="*", help="benchmark files to run (default: all)")
    args = parser.parse_args()
    for name in args.only or BENCHMARKS:
        print(f"== {name}", flush=True)
        subprocess.run([sys.executable, str(Path(__file__).parent / name), "--out", args.out], check=True)
