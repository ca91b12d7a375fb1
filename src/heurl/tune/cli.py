"""``heurl tune TUNE.yaml --out DIR``: check, run or resume a tune, print its generations, report."""

from __future__ import annotations

import math
import sys

import numpy as np

from heurl.errors import ConfigError
from heurl.tune.config import load_tune


def tune_command(args) -> None:
    overrides = dict(ga=dict(population=args.population, generations=args.generations, elites=args.elites),
                     retrain=dict(seeds=args.retrain_seeds))
    overrides = {section: {k: v for k, v in values.items() if v is not None}
                 for section, values in overrides.items()}
    tune = load_tune(args.tune, overrides, args.scale)
    shapes = math.prod(g.size() for g in tune.space.genes if g.static)
    ga = tune.ga
    print(f"{tune.name}: {ga.population} individuals x {ga.generations} generations of {tune.entry.name} on "
          f"{tune.study.tasks[0].name}, then the fittest and the untuned set on {tune.retrain.seeds} fresh "
          "seeds; "
          f"genes {', '.join(tune.space.names)}; "
          + ("every generation is one compiled program" if shapes == 1 else
             f"a generation is split into at most {shapes} compiled programs by its integer and choice "
             "genes"))
    if args.check:
        return
    if not args.out:
        raise ConfigError("--out", "is required to run a tune", "give the tune's folder, or --check")
    from heurl.tune.driver import BASE, WINNER, run_tune
    from heurl.tune.report import write_tune_report

    def show(record):
        fitness = np.array(record["fitness"], float)
        print(f"generation {record['generation'] + 1}/{ga.generations}: best {np.nanmax(fitness):.3f}, "
              f"median {np.nanmedian(fitness):.3f} ({record['wall_time_s']:.0f} s)", file=sys.stderr,
              flush=True)

    summary = run_tune(tune, args.out, show)
    report = write_tune_report(args.out)
    winner, retrained = summary.winner, summary.retrain
    print(f"{summary.generations_trained} generations trained, {summary.generations_stored} already stored, "
          f"{summary.wall_time_s:.1f} s; fittest: generation {winner['generation']} individual "
          f"{winner['individual']}, fitness {winner['fitness']:.3f}: {winner['values']}; retrained mean "
          f"fitness {np.mean(retrained[WINNER]['fitness']):.3f} "
          f"(untuned {np.mean(retrained[BASE]['fitness']):.3f})"
          f"; report {report}")
