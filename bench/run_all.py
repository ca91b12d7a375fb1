"""`make bench`: every benchmark, one after another, each writing JSON under --out."""

import argparse
import subprocess
import sys
from pathlib import Path

BENCHMARKS = ["frozenlake_qlearning.py"]

if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="bench/out")
    args = parser.parse_args()
    for name in BENCHMARKS:
        print(f"== {name}", flush=True)
        subprocess.run([sys.executable, str(Path(__file__).parent / name), "--out", args.out], check=True)
