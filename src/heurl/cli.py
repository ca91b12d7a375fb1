"""The ``heurl`` command."""

from __future__ import annotations

import os
import sys
import warnings

from heurl.arguments import HeurlArgumentParser, output_folder, positive_count, result_folder, scale_factor
from heurl.errors import ConfigError
from heurl.study.ray_backend import ChunkFailed


def main(argv: list[str] | None = None) -> int:
    parser = HeurlArgumentParser(prog="heurl", description="RL guided by heuristics that may be wrong")
    commands = parser.add_subparsers(dest="command", required=True)
    study = commands.add_parser("study", help="run, check and report studies").add_subparsers(
        dest="action", required=True)

    run = study.add_parser("run", help="train every run of a study, resuming what is stored")
    run.add_argument("study", help="study YAML file")
    run.add_argument("--out", required=True, help="result directory")
    run.add_argument("--workers", type=int, help="processes (default: the study's, else one per core)")
    run.add_argument("--chunk-runs", type=int, help="most runs per compiled batch")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--scale", type=float, default=1.0, help="multiply every training budget (for bigger machines)")
    run.add_argument("--only", nargs="+", metavar="NAME",
                     help="train only these algorithm labels or task names (a partial study; resume adds the rest)")
    run.add_argument("--shard", metavar="I/N", help="train only the I-th of N disjoint parts of the chunk list")
    run.add_argument("--report", action="store_true",
                     help="write DIR/report.md as each algorithm label's runs are all stored, and at the end")
    run.add_argument("--backend", choices=("local", "ray"), help="where chunks train (default: the study's)")
    run.add_argument("--address", help="ray: the cluster's HOST:PORT (default: start a local Ray instance)")

    check = study.add_parser("check", help="validate a study file and show its plan, training nothing")
    check.add_argument("study")
    check.add_argument("--scale", type=float, default=1.0, help="check the study with its budgets multiplied")
    check.add_argument("--out", help="result directory whose stored wall times the estimate uses")
    check.add_argument("--workers", type=int, help="processes the estimate assumes (default: as study run)")
    check.add_argument("--no-estimate", action="store_true", help="no time estimate (it may train a probe)")

    report = study.add_parser("report", help="write DIR/report.md, figures and tables from stored runs")
    report.add_argument("dir")

    status = study.add_parser("status", help="stored, missing and set-aside runs per label and task")
    status.add_argument("dir")

    merge = study.add_parser("merge", help="join result folders of one study (shards) into OUT")
    merge.add_argument("out")
    merge.add_argument("dirs", nargs="+", metavar="DIR")

    tune = commands.add_parser("tune", help="tune an algorithm's hyperparameters with the misleading-heuristics "
                               "paper's genetic algorithm (resumable), then retrain the fittest set")
    tune.add_argument("tune", help="tune YAML file")
    tune.add_argument("--out", help="tune directory (required unless --check)")
    tune.add_argument("--check", action="store_true", help="validate the file and show the plan, training nothing")
    tune.add_argument("--population", type=int, help="override ga.population")
    tune.add_argument("--generations", type=int, help="override ga.generations")
    tune.add_argument("--elites", type=int, help="override ga.elites")
    tune.add_argument("--retrain-seeds", type=int, help="override retrain.seeds")
    tune.add_argument("--scale", type=float, default=1.0, help="multiply the training budget")
    export = study.add_parser("export", help="write the stored runs' curves for other tools")
    export.add_argument("dir")
    export.add_argument("--tensorboard", metavar="OUT", required=True,
                        help="folder of TensorBoard runs, one per stored run (CleanRL's tag names)")

    init = study.add_parser("init", help="start a study file from a built-in one")
    init.add_argument("name", help="the new study's name; writes NAME.yaml")
    init.add_argument("--from", dest="source", required=True, help="built-in study, e.g. frozenlake")
    init.add_argument("--dir", default=".", help="folder to write NAME.yaml in")

    policy = commands.add_parser("policy", help="evaluate and render the policies a study stored")
    policy = policy.add_subparsers(dest="action", required=True)
    for name, text in (("evaluate", "play a stored policy's evaluation episodes again"),
                       ("render", "an episode of a stored policy as .gif, .mp4 or .png")):
        sub = policy.add_parser(name, help=text)
        sub.add_argument("dir", help="study result directory")
        sub.add_argument("run", help="run id (or its first characters)")
        sub.add_argument("--policy", choices=("final", "best"), default="final",
                         help="which stored parameters")
        sub.add_argument("--seed", type=int, help="fresh episodes from this seed (default: the stored ones)")
        if name == "evaluate":
            sub.add_argument("--episodes", type=int, help="episodes (default: the run's eval_episodes)")
        else:
            sub.add_argument("--out", required=True, help="FILE.gif, FILE.mp4 or FILE.png")

    add_algos_parser(commands)

    args = parser.parse_args(argv)
    warnings.formatwarning = _heurl_warnings_in_one_line(warnings.formatwarning)
    try:
        if args.command == "algos":
            print(algos_text(args.name))
        elif args.command == "tune":
            from heurl.tune.cli import tune_command

            tune_command(args)
        elif args.action == "run":
            from heurl.study.devices import leave_gpu_memory_to_workers

            leave_gpu_memory_to_workers()
            from heurl.study.config import load_study
            from heurl.study.run import run_study
            from heurl.study.scale import scaled_study
            from heurl.study.shards import parse_shard

            workers, chunk_runs = positive_count(args.workers, "--workers"), positive_count(args.chunk_runs,
                                                                                            "--chunk-runs")
            shard = parse_shard(args.shard) if args.shard is not None else None
            output_folder(args.out)
            study = scaled_study(load_study(args.study), scale_factor(args.scale))
            summary = run_study(study, args.out, workers, chunk_runs, not args.no_progress, args.only,
                                shard=shard, report=args.report, backend=args.backend, address=args.address)
            print(f"{summary.trained} runs trained, {summary.already_stored} already stored, "
                  f"{summary.wall_time_s:.1f} s; results in {args.out}")
        elif args.action == "check":
            from heurl.study.config import load_study
            from heurl.study.plan import plan_chunks, plan_runs
            from heurl.study.scale import scaled_study

            config = scaled_study(load_study(args.study), scale_factor(args.scale))
            runs = plan_runs(config)
            chunks = plan_chunks(config, runs)
            print(f"{config.name}: {len(runs)} runs in {len(chunks)} compiled chunks")
            from heurl.study.overview import chunk_lines

            print("\n".join(chunk_lines(chunks)))
            if not args.no_estimate:
                from heurl.study.estimate import estimate_study

                workers = positive_count(args.workers, "--workers")
                workers = workers or config.execution.workers or os.cpu_count() or 1
                print(estimate_study(chunks, workers, args.out).describe())
        elif args.action == "report":
            from heurl.report.markdown import write_report
            from heurl.study.run import STUDY_FILE

            path = write_report(result_folder(args.dir, STUDY_FILE))
            print(f"report written to {path}")
        elif args.action == "status":
            from heurl.study.status import study_status

            print(study_status(args.dir).text())
        elif args.action == "merge":
            from heurl.study.merge import merge_results

            merged = merge_results(args.out, args.dirs)
            print(f"{merged.added} runs merged into {args.out} ({merged.files} chunk files), "
                  f"{merged.already} already there")
        elif args.action == "export":
            from heurl.analysis.tensorboard import export_tensorboard

            runs = export_tensorboard(args.dir, args.tensorboard)
            print(f"{len(runs)} runs written to {args.tensorboard} (tensorboard --logdir {args.tensorboard})")
        elif args.action == "init":
            from heurl.study.builtin import init_study

            print(f"wrote {init_study(args.name, args.source, args.dir)}")
        elif args.action == "evaluate":
            from heurl.policy.evaluation import evaluate_policy, print_evaluation
            from heurl.policy.stored import StoredRun

            print_evaluation(evaluate_policy(StoredRun.load(args.dir, args.run), args.policy, args.episodes,
                                             args.seed))
        elif args.action == "render":
            from heurl.policy.rendering import render_policy

            print(f"wrote {render_policy(args.dir, args.run, args.out, args.policy, args.seed)}")
    except ConfigError as error:
        print(f"heurl: error: {error}", file=sys.stderr)
        return 2
    except ChunkFailed as error:  # the chunks stored before it stay stored; a rerun resumes
        print(f"heurl: error: {error}", file=sys.stderr)
        return 1
    return 0


def add_algos_parser(commands) -> None:
    algos = commands.add_parser("algos", help="the algorithms a study can name; `algos show NAME`: their "
                                "hyperparameters")
    show = algos.add_subparsers(dest="show").add_parser("show", help="every hyperparameter of one algorithm "
                                                         "with its type, default, allowed values and doc")
    show.add_argument("name", help="a built-in algorithm, or an import path package.module:ALGORITHM")
    algos.set_defaults(name=None)


def algos_text(name: str | None) -> str:
    """``heurl algos``: one line per algorithm; ``heurl algos show NAME``: its hyperparameter table."""
    from heurl.algos.registry import ALGORITHMS, algorithm
    from heurl.settings_tables import settings_text

    if name is not None:
        known = {n.lower(): n for n in ALGORITHMS}
        algo = algorithm(known.get(name.lower(), name), "NAME", os.getcwd())  # DQN or dqn
        return settings_text(algo.name, algo.config_class)
    width = max(map(len, ALGORITHMS))
    lines = [f"{n.ljust(width)}  budget in {a.budget_unit}"
             + (", discrete observations only" if a.needs_discrete_observations else "")
             for n, a in ALGORITHMS.items()]
    return "\n".join([*lines, "heurl algos show NAME: every hyperparameter of one"])


def _heurl_warnings_in_one_line(default):
    """heurl's own warnings (a damaged file set aside) in one line, ``heurl: warning: ...``."""
    def formatted(message, category, *rest):
        if category.__module__.startswith("heurl."):
            return f"heurl: warning: {message}\n"
        return default(message, category, *rest)
    return formatted


if __name__ == "__main__":
    sys.exit(main())
