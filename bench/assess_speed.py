"""Time of ``heurl heuristic assess`` on Taxi-v4 (500 states x 6 actions), imports and compilation included.

Each case is a fresh ``python -m heurl.cli heuristic assess`` process, timed from its start to its exit
(wall) and by the CPU time it used (user + system of the child, which a busy shared machine inflates
less than the wall time). Cases: the Taxi example with only the study's own heuristic (its 6 error
rates), and the full example with its 8 language-model heuristics (each compiled and checked once).
The goal (issue 21) is under 10 s.

    python bench/assess_speed.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "llm_heuristics" / "taxi.yaml"


def timed(study: Path) -> tuple[float, float]:
    """(wall s, CPU s) of one cold ``heurl heuristic assess`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "heurl.cli", "heuristic", "assess", str(study)], check=True,
                   capture_output=True, env=dict(os.environ, PYTHONPATH=str(ROOT / "src")))
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    data = yaml.safe_load(EXAMPLE.read_text())
    own_only = dict(data, assess={"reference": data["assess"]["reference"]})
    with tempfile.TemporaryDirectory(dir=EXAMPLE.parent) as folder:  # beside the example: its files resolve
        own = Path(folder) / "taxi_own_heuristic.yaml"
        own.write_text(yaml.safe_dump(dict(own_only, heuristic=dict(data["heuristic"],
                                                                       file="../taxi/correct.py"))))
        for name, study in (("study's heuristic only", own), ("with 8 LLM heuristics", EXAMPLE)):
            times = [timed(study) for _ in range(args.repeats)]
            best_wall, best_cpu = min(t[0] for t in times), min(t[1] for t in times)
            print(f"{name}: best of {args.repeats}: {best_wall:.1f} s wall, {best_cpu:.1f} s CPU "
                  f"(all wall: {', '.join(f'{t[0]:.1f}' for t in times)})")


if __name__ == "__main__":
    main()
