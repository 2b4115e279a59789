"""The `mpsval` command line (its contract: docs/design.md): one subcommand per function below.

    mpsval cases [--show NAME]                                       built-in cases, or one's case file
    mpsval run CASE [--method PRESET] [--dx L0] [--t-end T] [--out DIR] [--threads N] [--resume] [--quiet]
    mpsval info RUN_DIR                                              provenance and summary of a run
    mpsval export-vtk RUN_DIR [--every K]                            ParaView .vtp files + .pvd index
    mpsval plot RUN_DIR [--snapshot K ...]                           gauge pressures and snapshots as PNG
    mpsval vv [--profile quick|full] [--out DIR] [--data-dir DIR] [--strict] [--quiet]   the V&V campaign + report
    mpsval report VV_DIR                                             rebuild the report (HTML, markdown, plots)
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent


def default_data_dir() -> Path | None:
    """Reference data: $MPSVAL_DATA, else ../shared/data next to the repository when present."""
    if os.environ.get("MPSVAL_DATA"):
        return Path(os.environ["MPSVAL_DATA"])
    candidate = REPOSITORY.parent / "shared" / "data"
    return candidate if candidate.is_dir() else None


def command_vv(args: argparse.Namespace) -> int:
    from mpsval.io.progress import Progress
    from mpsval.vv import campaign

    if args.data_dir is not None and not args.data_dir.is_dir():
        raise UsageError(f"data directory {args.data_dir} does not exist")
    workers = campaign.Workers(args.scheduler, args.workers, usable_threads(args.threads, "vv"))
    try:
        path = campaign.run(campaign.PROFILES[args.profile], args.out, log=lambda line: print(line, flush=True),
                            data_dir=args.data_dir, workers=workers, progress=Progress.on_stderr(args.quiet))
    except campaign.CampaignInputError as error:
        raise UsageError(str(error)) from error
    from mpsval.io.vv_archive import read_vv_archive

    failures = campaign.strict_failures(read_vv_archive(path))
    if failures:
        print(f"{len(failures)} gated check(s) not met for operators or cases that a preset uses"
              + ("" if args.strict else " (reported; --strict makes them fail the run)") + ":", flush=True)
        for line in failures:
            print(f"  {line}", flush=True)
    if args.strict and failures:
        raise Failure(f"--strict: {len(failures)} gated check(s) not met (listed above and in {path.parent / 'index.html'})")
    return 0


def command_report(args: argparse.Namespace) -> int:
    from mpsval.vv import campaign, report

    path = args.vv_dir / campaign.ARCHIVE_NAME
    if not path.is_file():
        raise UsageError(f"no V&V archive {path} (run `mpsval vv --out {args.vv_dir}` first)")
    try:
        print(f"wrote {report.write_report(path, args.vv_dir)}")
    except (OSError, KeyError, ValueError, IndexError) as error:
        raise Failure(f"{path} is not a readable V&V archive ({type(error).__name__}: {error}); "
                      f"rebuild it with `mpsval vv --out {args.vv_dir}`") from error
    return 0


def command_cases(args: argparse.Namespace) -> int:
    from mpsval.cases.builtin import builtin_names, builtin_path, descriptions

    if args.show is not None:
        if args.show not in builtin_names():
            raise UsageError(f"--show {args.show!r} is no built-in case; built-in cases: {', '.join(builtin_names())}")
        # the file's own text, comments and all: what a user copies to start a case of their own
        sys.stdout.write(builtin_path(args.show).read_text(encoding="utf-8"))
        return 0
    for name, description in descriptions().items():
        print(f"{name:<22} {description}")
    return 0


def _load(case_argument: str):
    """A built-in case name or a case file."""
    from mpsval.cases.builtin import builtin_case, builtin_names

    if case_argument in builtin_names():
        return builtin_case(case_argument)
    from mpsval.cases.schema import CaseFileError, load_case

    if not Path(case_argument).suffix == ".toml" and not Path(case_argument).exists():
        raise CaseFileError(f"CASE {case_argument!r} is neither a built-in case ({', '.join(builtin_names())}) "
                            "nor a case file")
    return load_case(case_argument)


def _overrides(pairs: list[str]) -> dict:
    import tomllib

    overrides = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--option {pair!r} must be KEY=VALUE (a TOML value, e.g. beta=0.97 or ppe_solver=\"amg\")")
        try:
            overrides[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            overrides[key.strip()] = value
    return overrides


#: run flags that shape the run: a resume continues the run as it was created, so it refuses them
SHAPING_FLAGS = {"case": "CASE", "method": "--method", "dx": "--dx", "t_end": "--t-end", "option": "--option",
                 "on_leave": "--on-leave"}


def _check_run_flags(args: argparse.Namespace) -> None:
    if args.resume:
        if args.out is None:
            raise UsageError("--resume needs --out RUN_DIR (the run to continue)")
        given = [flag for name, flag in SHAPING_FLAGS.items() if getattr(args, name)]
        if given:
            raise UsageError(f"--resume continues {args.out} as it was created and takes no {', '.join(given)}; "
                             "to run longer use --extend-t-end T, to change the case start a new run with "
                             f"mpsval run {args.out / 'case.toml'} --out NEW_DIR")
    else:
        if args.extend_t_end is not None:
            raise UsageError("--extend-t-end continues a finished run: use it with --resume --out RUN_DIR")
        if args.case is None:
            raise UsageError("CASE is required (a built-in case, see `mpsval cases`, or a case file); "
                             "only --resume --out RUN_DIR goes without it")


def command_run(args: argparse.Namespace) -> int:
    from mpsval import runner
    from mpsval.cases.schema import CaseFileError
    from mpsval.io.progress import Progress
    from mpsval.method.options import OptionError

    _check_run_flags(args)
    out = args.out
    try:
        case = None
        if not args.resume:
            case = _load(args.case)
            out = out if out is not None else Path("runs") / case.name
            case = runner.prepare(case, out, args.method, args.dx, args.t_end, _overrides(args.option))
            if case.tank is None and not case.walls:
                print(f"mpsval run: note: case {case.name!r} has no [tank] and no [[wall]]: its fluid has no walls",
                      file=sys.stderr)
        outcome = runner.run(case, out, resume=args.resume, extend_t_end=args.extend_t_end,
                             checkpoint_every=args.checkpoint_every, on_leave=args.on_leave,
                             threads=usable_threads(args.threads, "run"),
                             argv=sys.argv, max_steps=args.max_steps, check_memory=not args.ignore_memory_check,
                             progress=Progress.on_stderr(args.quiet, args.progress_every))
    except (CaseFileError, OptionError, ValueError) as error:
        raise UsageError(str(error)) from error
    except runner.RunError as error:
        raise Failure(str(error), error.exit_code) from error
    print(f"{outcome.run_dir}: {outcome.steps} steps to t = {outcome.time:.6g} s, {outcome.snapshots} snapshots, "
          f"{outcome.seconds:.1f} s wall")
    return 0


def _read_run(action, run_dir: Path, what: str):
    """action() on a run directory, with the archive's errors as one line (exit 1)."""
    from mpsval.io import run_archive as ra

    try:
        return action()
    except (ra.NotARunError, ra.RequestError) as error:
        raise UsageError(str(error)) from error
    except ra.ArchiveError as error:
        raise Failure(str(error)) from error
    except (OSError, KeyError, ValueError, IndexError) as error:
        raise Failure(f"cannot {what} {run_dir}: its archive is unreadable or incomplete ({error})") from error


def command_info(args: argparse.Namespace) -> int:
    from mpsval.io.run_info import summary

    print(_read_run(lambda: summary(args.run_dir), args.run_dir, "summarise"))
    return 0


def command_export_vtk(args: argparse.Namespace) -> int:
    from mpsval.io import vtk as vtk_export

    index = _read_run(lambda: vtk_export.export(args.run_dir, args.every, args.out), args.run_dir, "export")
    print(f"wrote {index}")
    return 0


def command_plot(args: argparse.Namespace) -> int:
    from mpsval.io import plots as run_plots

    for path in _read_run(lambda: run_plots.plot_run(args.run_dir, args.snapshot, args.out), args.run_dir, "plot"):
        print(f"wrote {path}")
    return 0


class Failure(Exception):
    """A command that failed: one line on stderr and its exit code (1 unless given)."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


class UsageError(Failure):
    """Bad input (usage, case, options, paths): exit 2."""

    def __init__(self, message: str):
        super().__init__(message, 2)


def usable_threads(requested: int | None, command: str) -> int | None:
    """``--threads`` capped at the cores this process may run on: OpenMP with many more threads than
    cores only slows the kernels, and with tens of thousands its thread stacks crash the process. A
    cap is said on stderr."""
    if requested is None:
        return None
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if requested <= cores:
        return requested
    print(f"mpsval {command}: warning: --threads {requested} is more than the {cores} core(s) here; using {cores}",
          file=sys.stderr)
    return cores


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is out of range; it must be at least 1")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{value:g} is out of range; it must be a finite number > 0")
    return value


def add_quiet(command: argparse.ArgumentParser) -> None:
    command.add_argument("--quiet", action="store_true",
                         help="no progress on stderr (the bar, or the lines when stderr is not a terminal); errors "
                              "and warnings are still printed")


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line (argparse prints the usage block first) with exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _add_run_commands(commands) -> None:
    from mpsval import runner
    from mpsval.cases import ON_LEAVE
    from mpsval.io.progress import DEFAULT_EVERY
    from mpsval.method.options import PRESETS

    cases = commands.add_parser("cases", help="list the built-in cases, or print one's case file",
                                description="Built-in cases with a one-line description; each is a case file "
                                            "shipped in mpsval/cases/NAME/NAME.toml (its keys: docs/case-file.md).")
    cases.add_argument("--show", metavar="NAME", help="print the case file of the built-in case NAME")
    cases.set_defaults(handler=command_cases)

    run = commands.add_parser("run", help="run a case into a run directory",
                              description="Runs a built-in case or a TOML case file and writes the run archive "
                                          "(particles.nc, probes.nc, case.toml, run.json, mpsval.log, checkpoints/).")
    run.add_argument("case", metavar="CASE", nargs="?", default=None,
                     help="built-in case name (see `mpsval cases`) or case file; not needed with --resume")
    run.add_argument("--method", choices=sorted(PRESETS),
                     help="method preset (default: the case's); the case's [options] still apply over it, "
                          "and --option over those")
    run.add_argument("--dx", type=positive_float, help="particle spacing l0 in m (default: the case's)")
    run.add_argument("--t-end", type=positive_float, help="end time in s (default: the case's)")
    run.add_argument("--out", type=Path, help="run directory (default: runs/CASE_NAME)")
    run.add_argument("--threads", type=positive_int, help="OpenMP threads for the kernels")
    run.add_argument("--resume", action="store_true",
                     help="continue the run in --out from its newest checkpoint, exactly as it was created "
                          "(no CASE, --method, --dx, --t-end, --option or --on-leave)")
    run.add_argument("--extend-t-end", type=positive_float, metavar="T",
                     help="with --resume: continue the run to the later end time T (recorded in the archive history)")
    run.add_argument("--max-steps", type=positive_int, default=runner.MAX_STEPS, metavar="N",
                     help=f"stop a run whose projected step count exceeds N (default {runner.MAX_STEPS:g})")
    run.add_argument("--ignore-memory-check", action="store_true",
                     help="run even when the memory estimate exceeds the available memory")
    run.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                     help="override one method option (repeatable), e.g. --option beta=0.95")
    run.add_argument("--checkpoint-every", type=positive_int, default=10, metavar="K",
                     help="write a checkpoint every K snapshots (default 10)")
    run.add_argument("--on-leave", choices=ON_LEAVE,
                     help="a fluid particle leaving the domain stops the run or is deactivated and counted "
                          "(default: the case's on_leave, else stop)")
    run.add_argument("--progress-every", type=positive_float, default=DEFAULT_EVERY, metavar="SECONDS",
                     help="when stderr is not a terminal (a file, a pipe, a batch job), a progress line every "
                          f"SECONDS of wall time (default {DEFAULT_EVERY:g}); on a terminal a progress bar")
    add_quiet(run)
    run.set_defaults(handler=command_run)

    info = commands.add_parser("info", help="provenance and a summary of a run archive",
                               description="Prints what produced RUN_DIR and what it holds.")
    info.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    info.set_defaults(handler=command_info)

    vtk = commands.add_parser("export-vtk", help="write ParaView files for a run",
                              description="One .vtp file per completed snapshot and a .pvd time index in "
                                          "RUN_DIR/vtk/: the particles as vertices (a 2-D run in the x-z plane, "
                                          "y = 0; view it along -Y) with the point arrays p, velocity, n, "
                                          "free_surface, kind (0 fluid, 1 wall, 2 dummy; the field data kind_names "
                                          "names them) and id (the particle's id, the same in every snapshot). "
                                          "Threshold on kind 0 to 0 shows the fluid alone.")
    vtk.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    vtk.add_argument("--every", type=positive_int, default=1, metavar="K", help="every K-th snapshot (default 1)")
    vtk.add_argument("--out", type=Path, help="output directory (default: RUN_DIR/vtk)")
    vtk.set_defaults(handler=command_export_vtk)

    plot = commands.add_parser("plot", help="plot a run's gauge pressures and snapshots",
                               description="Writes RUN_DIR/plots/probes.png (pressure at every gauge against time) "
                                           "and one particle plot coloured by pressure per --snapshot (default: last).")
    plot.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    plot.add_argument("--snapshot", type=int, action="append", metavar="K",
                      help="snapshot index to plot (repeatable; negative counts from the end)")
    plot.add_argument("--out", type=Path, help="output directory (default: RUN_DIR/plots)")
    plot.set_defaults(handler=command_plot)


def parser() -> argparse.ArgumentParser:
    from mpsval.vv.campaign import PROFILES

    top = OneLineParser(prog="mpsval", description="V&V-grade MPS solver (Gotoh & Khayyer 2008).")
    top.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_run_commands(commands)

    vv = commands.add_parser("vv", help="run the V&V campaign and write its archive and report",
                             description="Operator verification (consistency ratios, convergence study, "
                                         "momentum invariants) and validation of the built-in cases against "
                                         "experiment for every preset, written to DIR/vv.nc, and the report "
                                         "DIR/index.html, DIR/report.md, DIR/plots/.")
    vv.add_argument("--profile", choices=sorted(PROFILES), default="quick",
                    help="campaign size (default: quick, every validation case coarse; full: the paper's "
                         "resolutions, hours; the README gives measured wall times)")
    vv.add_argument("--strict", action="store_true",
                    help="exit 1 when a gated check misses for an operator or a case that a preset uses "
                         "(default: report them and exit 0)")
    vv.add_argument("--out", type=Path, default=Path("reports/vv"), help="output directory (default: reports/vv)")
    vv.add_argument("--data-dir", type=Path, default=default_data_dir(),
                    help="reference data of the validation (default: $MPSVAL_DATA or ../shared/data; without "
                         "it the series it holds are recorded as 'no reference series')")
    vv.add_argument("--scheduler", metavar="ADDRESS",
                    help="run the campaign's runs on this Dask scheduler (e.g. tcp://host:8786, started with "
                         "`dask scheduler`, workers with `dask worker ADDRESS`; --out must be on a file system "
                         "they share); default: a LocalCluster on this machine")
    vv.add_argument("--workers", type=positive_int, metavar="N",
                    help="worker processes of the LocalCluster (default: one per core)")
    vv.add_argument("--threads", type=positive_int, metavar="N",
                    help="OpenMP threads per run (default: cores // workers, at least 1)")
    add_quiet(vv)
    vv.set_defaults(handler=command_vv)

    report = commands.add_parser("report", help="rebuild the report from an existing V&V archive",
                                 description="Reads VV_DIR/vv.nc and the run archives it names, and rewrites "
                                             "VV_DIR/index.html, VV_DIR/report.md and VV_DIR/plots/.")
    report.add_argument("vv_dir", type=Path, metavar="VV_DIR", help="directory holding vv.nc")
    report.set_defaults(handler=command_report)
    return top


def main(argv: list[str] | None = None) -> int:
    """Runs one command; every error is one line on stderr: exit 2 for bad input, 1 for a
    failure, 130 / 143 for SIGINT / SIGTERM, 141 (SIGPIPE's) without a word when the reader of stdout
    has gone, and a traceback only with --debug."""
    args = parser().parse_args(argv)
    try:
        status = args.handler(args)
        sys.stdout.flush()  # a closed pipe shows here rather than in the interpreter's shutdown
        return status
    except BrokenPipeError:
        # the reader of stdout has gone (`mpsval info RUN | head -1`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except Failure as error:
        print(f"mpsval {args.command}: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print(f"mpsval {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        if args.debug:
            raise
        print(f"mpsval {args.command}: unexpected {type(error).__name__}: {error} (rerun with mpsval --debug "
              "for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
