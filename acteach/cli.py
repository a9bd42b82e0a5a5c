"""Command line: ``python -m acteach list | run [TAG ...] | plot TAG ... | report [TAG
...] | sweep STUDY|TAG ...``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import settings
from .errors import ActeachError, SpecError
from .runner import BOOK_SEEDS, check_seeds
from .experiments import SPECS, VARIANTS, get_spec, valid_tags
from .specs import ExperimentSpec

QUICK_NOTE = ("With --quick (or ACTEACH_QUICK=1 in the environment), each "
              "experiment's quick version is trained instead (a few short epochs, as in "
              "the notebooks' quick mode): a demonstration, or a test of the command "
              "itself.")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "seeds", None) is not None:
        try:
            check_seeds(args.seeds)
        except SpecError as error:
            args.seed_parser.error(str(error))
    try:
        with settings.overridden(_flag_settings(args)):
            specs = [get_spec(tag) for tag in getattr(args, "tags", None) or []]
            return args.handler(args, specs)
    except ActeachError as error:
        print(f"acteach: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("acteach: interrupted; every run that had finished is in the results "
              "cache, and the same command trains the rest", file=sys.stderr)
        return 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acteach", description=(
        "Advantage Actor-Critic on CartPole-v0: the essay's eight experiments, "
        "reproduced."))
    commands = parser.add_subparsers(dest="command",
                                     metavar="{list,run,plot,report,sweep}")

    listing = commands.add_parser(
        "list", help="list the experiments and their hyperparameters",
        description="List the experiments: the essay's eight, then the variants.")
    listing.set_defaults(handler=_list)

    running = commands.add_parser(
        "run", help="train experiments (all eight when no tag is given)",
        description=("Train each experiment once per seed, or load finished runs from "
                     "the cache, and print their summaries."), epilog=QUICK_NOTE)
    running.add_argument("tags", nargs="*", metavar="TAG",
                         help=f"experiment tags; one of: {', '.join(valid_tags())}")
    _add_run_options(running)
    running.set_defaults(handler=_run)

    plotting = commands.add_parser(
        "plot", help="draw learning curves (training what is not cached)",
        description=("Draw return, actor-loss and critic-loss curves: one experiment "
                     "with per-seed lines, or several compared."), epilog=QUICK_NOTE)
    plotting.add_argument("tags", nargs="+", metavar="TAG", help="experiment tags")
    plotting.add_argument("--output", "-o", default=None,
                          help=("image file to write (default: TAG.png, or "
                                "comparison.png for several tags)"))
    _add_run_options(plotting)
    plotting.set_defaults(handler=_plot)

    reporting = commands.add_parser(
        "report", help="compare the cached runs with the 2019 runs (trains nothing)",
        description=("Compare each experiment's cached runs (with --replay, the book's "
                     "stored runs where the cache lacks them) with its five 2019 runs, "
                     "with tests, and show how five seeds at a time vary."))
    reporting.add_argument("tags", nargs="*", metavar="TAG",
                           help="experiment tags (default: all eight)")
    _add_seed_option(reporting, use="compare")
    _add_cache_option(reporting)
    _add_replay_option(reporting)
    reporting.set_defaults(handler=_report)
    _add_sweep_command(commands)
    return parser


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    _add_seed_option(parser)
    parser.add_argument("--workers", type=_positive, default=None,
                        help="worker processes (default: one per usable core)")
    parser.add_argument("--no-cache", action="store_true",
                        help=("train again even if the runs are cached "
                              "(the new runs replace them)"))
    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help=("train on the Ray cluster at ADDRESS "
                              f"(default: ${settings.RAY_ADDRESS}; else here)"))
    parser.add_argument("--quick", action="store_true",
                        help=f"each experiment's quick version (${settings.QUICK}=1)")
    _add_replay_option(parser)
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction,
                        default=None,
                        help=(f"show a progress bar, or not (${settings.PROGRESS}; "
                              "default: when a person watches)"))
    _add_cache_option(parser)


def _add_replay_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--replay", action="store_true",
                        help=("take runs the cache lacks from the book's stored results "
                              f"(${settings.REPLAY}=1)"))


def _add_cache_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cache", metavar="DIR", default=None,
                        help=f"the results cache (${settings.CACHE}; default "
                             "~/.cache/acteach)")


def _flag_settings(args: argparse.Namespace) -> dict[str, str | None]:
    """The flags given, as the settings they stand for (:mod:`acteach.settings`), which
    the command and the workers it starts then see; None where a flag was not given."""
    progress = getattr(args, "progress", None)
    return {settings.QUICK: "1" if getattr(args, "quick", False) else None,
            settings.REPLAY: "1" if getattr(args, "replay", False) else None,
            settings.CACHE: getattr(args, "cache", None),
            settings.PROGRESS: None if progress is None else str(int(progress)),
            settings.RAY_ADDRESS: getattr(args, "ray", None)}


def _add_seed_option(parser: argparse.ArgumentParser, use: str = "run") -> None:
    parser.add_argument("--seeds", type=_seed, nargs="+", default=list(BOOK_SEEDS),
                        metavar="SEED",
                        help=(f"seeds to {use} (default: the book's {len(BOOK_SEEDS)}, "
                              f"0 to {BOOK_SEEDS[-1]})"))
    parser.set_defaults(seed_parser=parser)  # its usage line heads a seed error


def _seed(text: str) -> int:
    return _integer_at_least(text, 0, "a seed must be a non-negative integer")


def _positive(text: str) -> int:
    return _integer_at_least(text, 1, "must be a positive integer")


def _integer_at_least(text: str, smallest: int, rule: str) -> int:
    """``text`` as an int of at least ``smallest``; otherwise argparse's one-line error
    says ``rule``."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < smallest:
        raise argparse.ArgumentTypeError(f"{rule}, got {text!r}")
    return value


def _list(args: argparse.Namespace, specs: list[ExperimentSpec]) -> int:
    rows = [("tag", "algorithm", "network", "target", "gamma", "batch", "epochs",
             "actor lr", "critic lr", "critic steps", "hidden", "activation")]
    for spec in [*SPECS.values(), *VARIANTS.values()]:
        rows.append((spec.tag, spec.algorithm, spec.network, spec.target,
                     f"{spec.gamma:g}", str(spec.batch_size), str(spec.max_epoch),
                     f"{spec.actor_lr:g}", f"{spec.critic_lr:g}", str(spec.critic_steps),
                     "x".join(map(str, spec.hidden)), spec.activation))
    widths = [max(len(row[column]) for row in rows) for column in range(len(rows[0]))]
    for index, row in enumerate(rows):
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip())
        if index == len(SPECS):
            print("variants:")
    return 0


def _run_specs(args: argparse.Namespace, specs: list[ExperimentSpec]):
    from .runner import run_many

    if settings.quick():
        specs = [spec.quick() for spec in specs]
    return run_many(specs, args.seeds, use_cache=not args.no_cache, workers=args.workers)


def _run(args: argparse.Namespace, specs: list[ExperimentSpec]) -> int:
    results = _run_specs(args, specs or list(SPECS.values()))
    for experiment in results.values():
        print(experiment.summary_text())
    return 0


def _plot(args: argparse.Namespace, specs: list[ExperimentSpec]) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .plots import plot_comparison, plot_experiment

    results = list(_run_specs(args, specs).values())
    figure = (plot_experiment(results[0]) if len(results) == 1
              else plot_comparison(results))
    output = args.output or (f"{results[0].spec.tag}.png" if len(results) == 1
                             else "comparison.png")
    figure.savefig(output, dpi=120)
    print(f"wrote {output}")
    return 0


def _report(args: argparse.Namespace, specs: list[ExperimentSpec]) -> int:
    from .report import cached_report

    print(cached_report(specs or list(SPECS.values()), args.seeds))
    return 0


# The sweep command: a study of the book, or a grid of variations of one experiment.

def _add_sweep_command(commands) -> None:
    sweeping = commands.add_parser(
        "sweep", help=("train a study (details, sensitivity) or a grid of variations of "
                       "one experiment"),
        description=("Train every point of a sweep once per seed, or load finished runs "
                     "from the cache, and print a line per point. A study trains its CI "
                     "subset (the book's default) unless --full is given; a TAG with "
                     "FIELD=VALUES trains every combination of the values."),
        epilog=("examples: sweep details --full; "
                "sweep OSPL-A actor_lr=1e-4,3e-4 quirks.terminal=done,terminated"))
    sweeping.add_argument("what", metavar="STUDY|TAG",
                          help="details, sensitivity, or an experiment tag")
    sweeping.add_argument("axes", nargs="*", metavar="FIELD=VALUES",
                          help=("with a TAG: a spec field or quirks.<field> and "
                                "comma-separated values"))
    sweeping.add_argument("--full", action="store_true",
                          help="a study's full grid (hours on two cores)")
    sweeping.add_argument("--list", action="store_true",
                          help="print the points and the runs to train, train nothing")
    _add_run_options(sweeping)
    sweeping.set_defaults(handler=_sweep)


def _sweep(args: argparse.Namespace, specs: list[ExperimentSpec]) -> int:
    from .studies import STUDIES, study
    from .sweeps import grid, parse_axis

    quick = settings.quick()
    if args.what in STUDIES:
        if args.axes:
            raise SpecError(f"the study {args.what} takes no FIELD=VALUES")
        sweep = study(args.what, args.full, args.seeds, quick=quick).sweep
    else:
        if not args.axes:
            raise SpecError(f"sweep {args.what} needs at least one FIELD=VALUES "
                            f"(or name a study: {', '.join(STUDIES)})")
        base = get_spec(args.what, quick=quick)
        sweep = grid(base, dict(parse_axis(text, base) for text in args.axes),
                     args.seeds)
    if args.list:
        print(f"sweep {sweep.name}: {len(sweep.points)} specs x {len(sweep.seeds)} seeds "
              f"= {sweep.runs} runs, {sweep.missing()} to train")
        print("\n".join(point.spec.tag for point in sweep.points))
        return 0
    results = sweep.run(use_cache=not args.no_cache, workers=args.workers)
    for experiment in results.values():
        print(experiment.summary_text().splitlines()[0])
    return 0
