"""The ``heurl`` command."""

from __future__ import annotations

import os
import sys
import warnings

from heurl import arguments as types
from heurl.arguments import HeurlArgumentParser, result_folder
from heurl.errors import ConfigError
from heurl.study.execution.ray_backend import ChunkFailed
from heurl.study.planning.shards import parse_shard


def command_parser() -> HeurlArgumentParser:
    """Every subcommand and its arguments, each typed (``heurl.arguments``), so that parsing alone
    refuses a bad value."""
    parser = HeurlArgumentParser(prog="heurl", description="RL guided by heuristics that may be wrong")
    commands = parser.add_subparsers(dest="command", required=True)
    study = commands.add_parser("study", help="run, check and report studies").add_subparsers(
        dest="action", required=True)

    run = study.add_parser("run", help="train every run of a study, resuming what is stored")
    run.add_argument("study", type=types.checked_path, help="study YAML file")
    run.add_argument("--out", type=types.output_folder, required=True, help="result directory")
    run.add_argument("--workers", type=types.workers,
                     help="processes (default: the study's, else one per core)")
    run.add_argument("--chunk-runs", type=types.chunk_runs, help="most runs per compiled batch")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--scale", type=types.scale_factor, default=1.0,
                     help="multiply every training budget (for bigger machines)")
    run.add_argument("--only", nargs="+", metavar="NAME",
                     help="train only these algorithm labels or task names (a partial study; resume adds the rest)")
    run.add_argument("--shard", type=parse_shard, metavar="I/N",
                     help="train only the I-th of N disjoint parts of the chunk list")
    run.add_argument("--report", action="store_true",
                     help="write DIR/report.md as each algorithm label's runs are all stored, and at the end")
    run.add_argument("--backend", choices=("local", "ray"), help="where chunks train (default: the study's)")
    run.add_argument("--address", type=types.address,
                     help="ray: the cluster's HOST:PORT (default: start a local Ray instance)")

    check = study.add_parser("check", help="validate a study file and show its plan, training nothing")
    check.add_argument("study", type=types.checked_path)
    check.add_argument("--scale", type=types.scale_factor, default=1.0,
                       help="check the study with its budgets multiplied")
    check.add_argument("--out", type=types.existing_folder,
                       help="result directory whose stored wall times the estimate uses")
    check.add_argument("--workers", type=types.workers,
                       help="processes the estimate assumes (default: as study run)")
    check.add_argument("--no-estimate", action="store_true", help="no time estimate (it may train a probe)")

    report = study.add_parser("report", help="write DIR/report.md, figures and tables from stored runs")
    report.add_argument("dir", type=types.checked_path)

    status = study.add_parser("status", help="stored, missing and set-aside runs per label and task")
    status.add_argument("dir", type=types.checked_path)

    merge = study.add_parser("merge", help="join result folders of one study (shards) into OUT")
    merge.add_argument("out", type=types.output_folder, metavar="OUT")
    merge.add_argument("dirs", type=types.checked_path, nargs="+", metavar="DIR")

    tune = commands.add_parser("tune", help="tune an algorithm's hyperparameters with the misleading-heuristics "
                               "paper's genetic algorithm (resumable), then retrain the fittest set")
    tune.add_argument("tune", type=types.checked_path, help="tune YAML file")
    tune.add_argument("--out", type=types.output_folder, help="tune directory (required unless --check)")
    tune.add_argument("--check", action="store_true", help="validate the file and show the plan, training nothing")
    tune.add_argument("--population", type=types.population, help="override ga.population")
    tune.add_argument("--generations", type=types.generations, help="override ga.generations")
    tune.add_argument("--elites", type=types.elites, help="override ga.elites")
    tune.add_argument("--retrain-seeds", type=types.retrain_seeds, help="override retrain.seeds")
    tune.add_argument("--scale", type=types.scale_factor, default=1.0, help="multiply the training budget")
    export = study.add_parser("export", help="write the stored runs' curves for other tools")
    export.add_argument("dir", type=types.checked_path)
    export.add_argument("--tensorboard", type=types.output_folder, metavar="OUT", required=True,
                        help="folder of TensorBoard runs, one per stored run (CleanRL's tag names)")
    for reader in (report, status, export):
        _code_argument(reader)

    init = study.add_parser("init", help="start a study file from a built-in one")
    init.add_argument("name", help="the new study's name; writes NAME.yaml")
    init.add_argument("--from", dest="source", required=True, help="built-in study, e.g. frozenlake")
    init.add_argument("--dir", type=types.checked_path, default=".", help="folder to write NAME.yaml in")

    heuristic = commands.add_parser("heuristic", help="measure heuristics against a reference").add_subparsers(
        dest="action", required=True)
    assess = heuristic.add_parser("assess", help="each heuristic's disagreement with the reference and, with "
                                  "--out, its predicted success per algorithm (trains nothing)")
    assess.add_argument("study", type=types.checked_path,
                        help="study YAML file (its assess: section says what to assess)")
    assess.add_argument("--out", type=types.checked_path,
                        help="result folder of a stored tolerance study of the same task")
    assess.add_argument("--csv", type=lambda path: types.output_file(path, "--csv"), help="also write the table to this CSV file")

    policy = commands.add_parser("policy", help="evaluate and render the policies a study stored")
    policy = policy.add_subparsers(dest="action", required=True)
    for name, text in (("evaluate", "play a stored policy's evaluation episodes again"),
                       ("render", "an episode of a stored policy as .gif, .mp4 or .png")):
        sub = policy.add_parser(name, help=text)
        sub.add_argument("dir", type=types.checked_path, help="study result directory")
        sub.add_argument("run", help="run id (or its first characters)")
        sub.add_argument("--policy", choices=("final", "best"), default="final",
                         help="which stored parameters")
        sub.add_argument("--seed", type=types.seed,
                         help="fresh episodes from this seed (default: the stored ones)")
        _code_argument(sub)
        if name == "evaluate":
            sub.add_argument("--episodes", type=types.episodes,
                             help="episodes (default: the run's eval_episodes)")
        else:
            sub.add_argument("--out", type=types.output_file, required=True,
                             help="FILE.gif, FILE.mp4 or FILE.png")
    add_algos_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = command_parser().parse_args(argv)
    except SystemExit as exit_:  # a refused argument (its line is printed), or --help
        return exit_.code
    warnings.formatwarning = _heurl_warnings_in_one_line(warnings.formatwarning)
    try:
        if args.command == "algos":
            print(algos_text(args.name))
        elif args.command == "tune":
            from heurl.tune.cli import tune_command

            tune_command(args)
        elif args.command == "heuristic":
            _assess_command(args)
        elif args.action == "run":
            from heurl.study.execution.devices import leave_gpu_memory_to_workers

            leave_gpu_memory_to_workers()
            from heurl.study.execution.run import run_study
            from heurl.study.file.config import load_study
            from heurl.study.file.scale import scaled_study

            study = scaled_study(load_study(args.study), args.scale)
            write_report = None
            if args.report:  # the analysis stack, only where a report is asked for
                from heurl.report.markdown import write_report
            summary = run_study(study, args.out, args.workers, args.chunk_runs, not args.no_progress,
                                args.only, shard=args.shard, report=write_report, backend=args.backend,
                                address=args.address)
            print(f"{summary.trained} runs trained, {summary.already_stored} already stored, "
                  f"{summary.wall_time_s:.1f} s; results in {args.out}")
        elif args.action == "check":
            from heurl.study.file.config import load_study
            from heurl.study.file.scale import scaled_study
            from heurl.study.planning.plan import plan_chunks, plan_runs
            from heurl.user_code import imports

            before = len(imports)
            config = scaled_study(load_study(args.study), args.scale)
            runs = plan_runs(config)
            chunks = plan_chunks(config, runs)
            print(f"{config.name}: {len(runs)} runs in {len(chunks)} compiled chunks")
            from heurl.study.planning.overview import chunk_lines

            print("\n".join(chunk_lines(chunks)))
            # the study's own code that checking it ran (each worker of a run imports it too)
            print("".join(f"imports {name} (its top-level code runs)\n" for name in imports[before:]), end="")
            if not args.no_estimate:
                from heurl.study.execution.estimate import estimate_study

                workers = args.workers or config.execution.workers or os.cpu_count() or 1
                print(estimate_study(chunks, workers, args.out).describe())
        elif args.action == "report":
            from heurl.report.markdown import write_report
            from heurl.study.storage.store import STUDY_FILE

            path = write_report(result_folder(args.dir, STUDY_FILE), args.code)
            print(f"report written to {path}")
        elif args.action == "status":
            from heurl.study.storage.status import study_status

            print(study_status(args.dir, args.code).text())
        elif args.action == "merge":
            from heurl.study.storage.merge import merge_results

            merged = merge_results(args.out, args.dirs)
            print(f"{merged.added} runs merged into {args.out} ({merged.files} chunk files), "
                  f"{merged.already} already there")
        elif args.action == "export":
            from heurl.analysis.tensorboard import export_tensorboard

            runs = export_tensorboard(args.dir, args.tensorboard, args.code)
            print(f"{len(runs)} runs written to {args.tensorboard} (tensorboard --logdir {args.tensorboard})")
        elif args.action == "init":
            from heurl.study.file.builtin import init_study

            print(f"wrote {init_study(args.name, args.source, args.dir)}")
        elif args.action == "evaluate":
            from heurl.policy.evaluation import evaluate_policy, print_evaluation
            from heurl.policy.stored import StoredRun

            print_evaluation(evaluate_policy(StoredRun.load(args.dir, args.run, args.code), args.policy,
                                             args.episodes, args.seed))
        elif args.action == "render":
            from heurl.policy.rendering import render_policy

            print(f"wrote {render_policy(args.dir, args.run, args.out, args.policy, args.seed, args.code)}")
    except ConfigError as error:
        print(f"heurl: error: {error}", file=sys.stderr)
        return 2
    except ChunkFailed as error:  # the chunks stored before it stay stored; a rerun resumes
        print(f"heurl: error: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # a full disk, a read-only folder: every write is atomic, none half-written
        print(f"heurl: error: {error.filename or 'a write'}: {error.strerror or error} (make room or choose "
              "a folder you can write to, then run the command again: what is stored is intact)",
              file=sys.stderr)
        return 1
    return 0


def _code_argument(parser) -> None:
    parser.add_argument("--code", metavar="FOLDER", help="the folder of the study's own Python files "
                        "(default: the one its `study run` recorded; a merged folder records none)")


def _assess_command(args) -> None:
    """``heurl heuristic assess``: the table printed, and written to ``--csv`` once it is complete."""
    import pandas

    from heurl.assess.assess import assessment, stored_results
    from heurl.study.file.config import load_study
    from heurl.study.storage.atomic import atomic_write_text

    study = load_study(args.study)
    results = None if args.out is None else stored_results(args.out)  # loaded once, for all that follows
    table = assessment(study, results)
    with pandas.option_context("display.width", 200, "display.max_columns", None):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        if results is not None and any(c.startswith("measured_success_") for c in table.columns):
            from heurl.assess.calibration import prediction_quality

            quality = prediction_quality(table, results)  # at the stored study's analysis.confidence
            if len(quality):
                confidence = results.study.analysis.confidence
                print("\nHow well each measure predicts the measured success over the assessed heuristics "
                      f"(Spearman's rho, {confidence:.0%} bootstrap interval over heuristics and seeds):")
                print(quality.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    if args.csv:
        atomic_write_text(args.csv, table.to_csv(index=False))
        print(f"written to {args.csv}")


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
