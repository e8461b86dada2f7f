"""The ``repik`` command line: ``reproduce``, ``run``, ``drift``, ``design``, ``check``,
``sweep``, ``export`` (and ``inspect``, ``schema``).

Every user error (a :class:`~repik.errors.RepikError`) ends the program with one line
on standard error and exit status 2, with no traceback and no files written.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from repik._version import __version__
from repik.errors import InputError, RepikError
from repik.files import CAP_VARIABLE, INPUT_CAPS, MAX_CAP_MIB, cap_mib, raised_caps, write_file
from repik.limits import MAX_CYCLES, MAX_DRIFT_WORK, MAX_STARTS

EXIT_USAGE = 2
EXIT_INTERNAL = 1
OUT_SUFFIXES = {
    "run": "-results",
    "drift": "-drift",
    "design": "-design",
    "check": "-check",
    "sweep": "-out",
}
EXIT_FAILED = 3  # some controls failed; the others' results were written
MESSAGE_CHARS = 400  # a longer error line is cut (a huge user value would flood the terminal)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``repik`` script; returns the exit status.

    Every failure is one line on stderr: exit 2 for bad input (a :class:`RepikError`,
    input nested too deeply, a job too large for memory), 1 for an internal error (with
    the traceback only under ``--debug``), 130 on Ctrl-C. Warnings of the libraries
    underneath stay off stderr unless ``--debug`` is given.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        raised = (
            None if args.max_input_mib is None else cap_mib(args.max_input_mib, "--max-input-mib")
        )
        with warnings.catch_warnings(), raised_caps(raised), _progress(args):
            if not args.debug:
                warnings.simplefilter("ignore")
            return handler(args)
    except RepikError as exc:
        return _fail(f"error: {exc}", EXIT_USAGE)
    except RecursionError:
        return _fail("error: the input is nested too deeply to read", EXIT_USAGE)
    except MemoryError:
        return _fail("error: out of memory: the job is too large for this machine", EXIT_USAGE)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except Exception as exc:  # anything else is a bug: say so in one line
        if args.debug:
            traceback.print_exc()
        hint = "" if args.debug else "; rerun with --debug for the traceback"
        return _fail(
            f"internal error: {type(exc).__name__}: {exc} (please report it{hint})", EXIT_INTERNAL
        )


def _fail(message: str, status: int) -> int:
    """Print ``repik: message`` as one line, cut to :data:`MESSAGE_CHARS`; return ``status``."""
    line = " ".join(message.split())
    if len(line) > MESSAGE_CHARS:
        line = f"{line[:MESSAGE_CHARS]}… ({len(line) - MESSAGE_CHARS} more characters)"
    print(f"repik: {line}", file=sys.stderr)
    return status


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="repik",
        description=(
            "Repeatable inverse kinematics for kinematically redundant arms: analyse, "
            "design and simulate generalized inverses that bring the arm back to the "
            "same joints every cycle."
        ),
    )
    parser.add_argument("--version", action="version", version=f"repik {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show library warnings, and the traceback of an internal error",
    )
    caps = ", ".join(f"{kind} files {mib} MiB" for kind, mib in INPUT_CAPS.items())
    parser.add_argument(
        "--max-input-mib",
        metavar="N",
        help=f"raise the cap on every input file to N MiB (1…{MAX_CAP_MIB}) for this run, as "
        f"{CAP_VARIABLE}=N does; the caps are {caps}",
    )
    commands = parser.add_subparsers(
        title="commands", required=True, metavar="COMMAND", parser_class=_Command
    )
    _add_reproduce(commands)
    _add_run(commands)
    _add_drift(commands)
    _add_design(commands)
    _add_check(commands)
    _add_sweep(commands)
    _add_report(commands)
    _add_inspect(commands)
    _add_schema(commands)
    _add_export(commands)
    return parser


class _Command(argparse.ArgumentParser):
    """A subcommand's parser that can add its options on first use (when it parses or
    prints help): ``repik drift`` and ``repik sweep`` name constants of the Dask and
    drift-map modules in their help, which every other command need not import."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.deferred: list[Callable[[argparse.ArgumentParser], None]] = []

    def complete(self) -> None:
        """Add the deferred options (once)."""
        while self.deferred:
            self.deferred.pop(0)(self)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self.complete()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self.complete()
        return super().format_usage()

    def format_help(self) -> str:
        self.complete()
        return super().format_help()


class _Help(argparse.HelpFormatter):
    """Wraps descriptions as usual but prints a multi-line epilog (an example file) as
    it is written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _example(command: str) -> str:
    """The epilog of ``command``: its smallest valid input file, and where the rest is."""
    from repik.experiment.schema import MINIMAL

    return (
        f"a minimal input file (every key, with defaults and units: repik schema {command}):"
        f"\n\n{MINIMAL[command]}"
    )


def _add_export(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "export",
        help="export a control as dependency-free C99 (P.h and P.c) for a controller loop",
        description=(
            "Write DIR/P.h and DIR/P.c: the control's q̇ = G(q) ẋ, forward kinematics, "
            "Jacobian and margin as C99 on libm alone (no allocation, no mutable globals). "
            "FILE is an experiment file (choose its control with --control) or a design.json."
        ),
    )
    sub.add_argument("file", metavar="FILE", help="experiment file (.toml) or design.json")
    sub.add_argument("--control", metavar="NAME", help="the experiment's control to export")
    sub.add_argument("--prefix", metavar="P", required=True, help="C name prefix: P_velocity, …")
    sub.add_argument("--out", metavar="DIR", required=True, help="output folder")
    sub.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty folder that repik did not create (never replaces a "
        "file there)",
    )
    sub.add_argument(
        "--task",
        action="store_true",
        help="also write DIR/P_task.h: the experiment's start, circle path, speed and "
        "cycles as C macros",
    )
    sub.add_argument("--quiet", action="store_true", help="no summary line")
    sub.set_defaults(handler=_export)


def _export(args: argparse.Namespace) -> int:
    from repik.export import export_c
    from repik.export.command import load_control, load_task
    from repik.report.output import check_output_dir, staged_output

    check_output_dir(args.out, force=args.force)
    inverse, origin = load_control(args.file, args.control)
    exported = export_c(inverse, args.prefix, origin)
    task = load_task(args.file, exported.prefix) if args.task else None
    with staged_output(args.out, force=args.force) as stage:
        write_file(stage / f"{exported.prefix}.h", exported.header)
        write_file(stage / f"{exported.prefix}.c", exported.source)
        if task is not None:
            write_file(stage / f"{exported.prefix}_task.h", task)
    if not args.quiet:
        also = f" and {exported.prefix}_task.h" if task is not None else ""
        print(f"wrote {Path(args.out) / exported.prefix}.h, .c{also}")
    return 0


def _add_schema(commands: argparse._SubParsersAction[_Command]) -> None:
    from repik.experiment.schema import KINDS

    sub = commands.add_parser(
        "schema",
        help="print the annotated schema of an input file (every key, default and unit)",
        description=(
            "Print every key of the input file of a command, with its type, default and "
            "unit, alternatives as comments. The schema is itself a valid file: "
            "repik schema run > my.toml gives an experiment to edit."
        ),
    )
    sub.add_argument(  # checked by schema_text: an unknown kind is one line, exit 2
        "kind",
        metavar="{" + ",".join(KINDS) + "}",
        help="the command whose input file is shown",
    )
    sub.set_defaults(handler=_schema)


def _schema(args: argparse.Namespace) -> int:
    from repik.experiment.schema import schema_text

    sys.stdout.write(schema_text(args.kind))
    return 0


def _common(
    sub: argparse.ArgumentParser,
    default_out: str | None,
    *,
    command: str | None = None,
    results: str = "results.json",
) -> None:
    """``--out`` (its default ``default_out``, or named after the input file by
    ``OUT_SUFFIXES[command]``) and the other output options."""
    shown = default_out
    if shown is None and command is not None:
        suffix = OUT_SUFFIXES[command]
        shown = f"the file's name with {suffix} for its extension, in the working directory"
    out_help = "output folder" + (f" (default: {shown})" if shown else "")
    sub.add_argument("--out", metavar="DIR", default=default_out, help=out_help)
    sub.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty folder that repik did not create (never deletes or "
        "replaces a file there)",
    )
    sub.add_argument("--quiet", action="store_true", help="no progress or table output")
    sub.add_argument("--json", action="store_true", help=f"print {results} to standard output")
    sub.add_argument("--no-figures", action="store_true", help="skip the figures")
    if command is not None and command != "sweep":  # a sweep's points have their folders
        sub.add_argument(
            "--report",
            action="store_true",
            help="also write report.html: one self-contained interactive page (no network)",
        )


def _add_reproduce(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "reproduce",
        help="reproduce the paper's example: designs, simulations, table, figures",
        description=(
            "Design the repeatable inverses nearest to the pseudoinverse for the PPR arm "
            "by method 1 and the direct method, simulate them and the pseudoinverse on "
            "the 3 m square from θ = 0, print a table, write results.json and figures."
        ),
    )
    sub.add_argument("--cycles", type=int, default=5, metavar="N", help="cycles (default: 5)")
    sub.add_argument(
        "--orientation",
        choices=("ccw", "cw"),
        default="ccw",
        help="square corner order: ccw A→B→C→D (default) or cw A→D→C→B",
    )
    sub.add_argument(
        "--region",
        nargs=2,
        type=float,
        metavar=("A", "B"),
        default=None,
        help="θ₃ design region in rad (default: −π/12 π/12)",
    )
    sub.add_argument(
        "--r-max",
        type=float,
        default=0.9,
        metavar="R",
        help="direct-method bound √(α²+β²) ≤ R, below 1 (default: 0.9)",
    )
    _common(sub, "repik-paper")
    _force_large(sub, "simulate even where the samples' estimated memory exceeds the free memory")
    sub.set_defaults(handler=_reproduce)


def _add_file_command(
    commands: argparse._SubParsersAction[_Command],
    name: str,
    dest: str,
    metavar: str,
    what: str,
    help: str,
    description: str,
    handler: Callable[[argparse.Namespace], int],
) -> argparse.ArgumentParser:
    """A subcommand ``repik NAME FILE`` (``FILE`` in ``args.<dest>``) with the common
    output options."""
    sub = commands.add_parser(
        name, help=help, description=description, epilog=_example(name), formatter_class=_Help
    )
    sub.add_argument(dest, metavar=metavar, help=what)
    _common(sub, None, command=name, results="design.json" if name == "design" else "results.json")
    _force_large(sub, FORCE_HELP[name])
    sub.set_defaults(handler=handler)
    return sub


FORCE_HELP = {
    "run": "simulate even where the recorded trajectories' estimated memory exceeds the "
    "free memory",
    "design": "design even where the span's estimated memory exceeds the free memory",
    "check": "check even where the residuals' and the circle's estimated memory exceeds "
    "the free memory",
}


def _force_large(sub: argparse.ArgumentParser, help: str) -> None:
    """``--force-large``: run a job whose memory estimate exceeds the free memory."""
    sub.add_argument("--force-large", action="store_true", help=help)


def _default_out(args: argparse.Namespace, file: str, suffix: str) -> str:
    """``--out``, or ``<file stem><suffix>``; refused if it holds a user's files."""
    from repik.report.output import check_output_dir

    out_dir = str(args.out or Path(file).with_suffix("").name + suffix)
    check_output_dir(out_dir, force=args.force)
    return out_dir


def _add_run(commands: argparse._SubParsersAction[_Command]) -> None:
    _add_file_command(
        commands,
        "run",
        "experiment",
        "EXPERIMENT.toml",
        "experiment file",
        help="simulate every control of an experiment file (TOML)",
        description=(
            "Simulate every control of EXPERIMENT.toml on its closed path, write "
            "results.json (end of each cycle, drift, joint speed, tracking error, Lie "
            "bracket residual near the start, and per cycle the effort ∮‖q̇‖² dt, the "
            "excess effort ∮‖q̇ − G_d ẋ‖² dt over the [compare] desired inverse, default "
            "the pseudoinverse, and the cycle change ‖q_k − q_(k−1)‖) and figures."
        ),
        handler=_run,
    )


def _add_report(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "report",
        help="write DIR/report.html, the interactive report of a run/drift/design/check folder",
        description=(
            "Run the input file that DIR/results.json (or DIR/design.json) holds again (a "
            "drift map from the starts of DIR/drift.npz) and write DIR/report.html: one "
            "self-contained page with every plot and script inlined, which opens from disk "
            "with no network."
        ),
    )
    sub.add_argument(
        "folder", metavar="DIR", help="an output folder of repik run/drift/design/check"
    )
    sub.add_argument(
        "--inputs",
        metavar="FOLDER",
        help="where the files the input names (a URDF) are (default: the working directory)",
    )
    sub.add_argument("--quiet", action="store_true", help="no progress or summary line")
    _force_large(sub, "re-run a drift map beyond repik drift's bounds on its size")
    sub.set_defaults(handler=_report_folder)


def _report_folder(args: argparse.Namespace) -> int:
    from repik.report.html_folder import folder_report
    from repik.report.html_report import REPORT_NAME
    from repik.report.output import MARKER, staged_output

    folder = Path(args.folder)
    if not (folder / MARKER).is_file():  # before any work: only repik's folders are written
        raise InputError(
            f"{folder}: not an output folder of repik (no {MARKER} there); repik report "
            "writes report.html only into the folders repik run, drift, design and check made"
        )
    page = folder_report(args.folder, args.inputs, _reporter(args), force_large=args.force_large)
    with staged_output(args.folder) as stage:
        write_file(stage / REPORT_NAME, page)
    if not args.quiet:
        print(f"wrote {Path(args.folder) / REPORT_NAME}")
    return 0


def _add_inspect(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "inspect",
        help="what an experiment file builds, without simulating (writes nothing)",
        description=(
            "Print the arm, q0 and f(q0), the Jacobian's conditioning there, the joint "
            "limits, the path and its closed length, the integrator and every control's "
            "margin at q0; nothing is simulated or written."
        ),
    )
    sub.add_argument("experiment", metavar="EXPERIMENT.toml", help="experiment file")
    sub.set_defaults(handler=_inspect)


def _inspect(args: argparse.Namespace) -> int:
    from repik.experiment import load_experiment
    from repik.report.inspect import inspect_table

    print(inspect_table(load_experiment(args.experiment)))
    return 0


def _add_drift(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "drift",
        help="drift map: every control of an experiment file from many starts",
        description=(
            "Drive every control of EXPERIMENT.toml around its path from many starts near "
            "[start].q (drawn in a box, or read from a file) with the batched fixed-step "
            "integrator; write drift.npz (every start's end of each cycle, drift, effort, "
            "excess effort, cycle change and tracking error per cycle), results.json "
            "(their quantiles, worst starts, singular counts) and figures."
        ),
        formatter_class=_Help,
    )
    sub.deferred.append(_drift_options)


def _drift_options(sub: argparse.ArgumentParser) -> None:
    sub.epilog = _example("drift")
    sub.add_argument("experiment", metavar="EXPERIMENT.toml", help="experiment file")
    source = sub.add_mutually_exclusive_group(required=True)
    source.add_argument("--starts", type=int, metavar="N", help="draw N starts in the box")
    source.add_argument(
        "--from-file", metavar="FILE", help="read the starts from FILE (.npy or .csv, a row each)"
    )
    sub.add_argument(
        "--box",
        type=float,
        nargs="+",
        metavar="HALF_WIDTH",
        help="half-width of the box about [start].q, one number or one per joint, rad or m "
        "(default: 0.2); clipped to the joint limits",
    )
    sub.add_argument("--seed", type=int, default=0, help="seed of the drawn starts (default: 0)")
    sub.add_argument(
        "--mode",
        choices=("project", "relative"),
        default="project",
        help="project each start onto the path's start pose (default), or follow the path "
        "translated to each start's own tip",
    )
    sub.add_argument("--cycles", type=int, metavar="K", help="cycles (default: the file's)")
    sub.add_argument(
        "--control", action="append", metavar="NAME", help="only this control (repeatable)"
    )
    _force_large(
        sub,
        f"run a job of more than {MAX_DRIFT_WORK:.0e} integrator steps per control, or "
        "whose estimated memory exceeds the free memory",
    )
    sub.add_argument(
        "--joints",
        type=int,
        nargs=2,
        default=(1, 2),
        metavar=("I", "J"),
        help="the two joints (1…n) of the drift map figure (default: 1 2)",
    )
    _add_cluster(sub)
    _common(sub, None, command="drift")
    sub.set_defaults(handler=_drift)


def _add_workers(sub: argparse.ArgumentParser, what: str, default: str) -> None:
    """``--workers`` and ``--scheduler``: where the tasks (``what``) run."""
    from repik.experiment.drift_dask import CONNECT_TIMEOUT

    sub.add_argument(
        "--workers",
        type=int,
        metavar="W",
        help=f"run {what} on a local Dask cluster of W single-threaded worker processes "
        f"(default: {default})",
    )
    sub.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run them on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786); "
        f"refused if it does not answer within {CONNECT_TIMEOUT:g} s",
    )


def _add_cluster(sub: argparse.ArgumentParser) -> None:
    """``repik drift``'s ``--workers``, ``--scheduler``, ``--chunk`` and ``--zarr``."""
    from repik.experiment.drift import CHUNK
    from repik.report.drift_store import STORE_STARTS

    _add_workers(sub, "the blocks of starts", "in this process")
    sub.add_argument(
        "--chunk",
        type=int,
        default=CHUNK,
        metavar="C",
        help=f"starts per block, one task each (default: {CHUNK}); the results do not "
        "depend on it",
    )
    sub.add_argument(
        "--zarr",
        action="store_true",
        help=f"write drift.zarr (a Zarr store, block by block) instead of drift.npz; the "
        f"default above {STORE_STARTS} starts",
    )


def _bounded(option: str, value: int | None, maximum: int, minimum: int = 1) -> None:
    """Refuse ``value`` (``None``: not given) outside ``[minimum, maximum]``."""
    if value is not None and not minimum <= value <= maximum:
        raise InputError(f"{option} must be in {minimum}…{maximum}, got {value}")


def _box(half_widths: list[float]) -> float | list[float]:
    """``--box 0.3`` is one half-width for every joint, as the README writes it."""
    return half_widths[0] if len(half_widths) == 1 else half_widths


@contextlib.contextmanager
def _progress(args: argparse.Namespace) -> Iterator[None]:
    """The command's progress while it runs: ``  … line`` on stderr, repeated with the
    seconds since when a wait goes silent (a :class:`~repik.design.progress.Heartbeat`);
    nothing under ``--quiet`` or ``--json``, or for a command without those options."""
    if getattr(args, "quiet", True) or getattr(args, "json", False):
        args.progress = _silent
        yield
        return
    from repik.design.progress import Heartbeat

    with Heartbeat(lambda line: print(f"  … {line}", file=sys.stderr, flush=True)) as say:
        args.progress = say
        yield


def _silent(message: str) -> None:
    """Progress under ``--quiet``: nothing."""


def _reporter(args: argparse.Namespace) -> Callable[[str], None]:
    progress: Callable[[str], None] = getattr(args, "progress", _silent)
    return progress


def _reproduce(args: argparse.Namespace) -> int:
    from repik.design.method1 import PAPER_REGION
    from repik.paper import reproduce_paper
    from repik.report.output import check_output_dir
    from repik.report.results import paper_results
    from repik.report.table import paper_table

    _bounded("--cycles", args.cycles, MAX_CYCLES)
    check_output_dir(args.out, force=args.force)
    region = tuple(args.region) if args.region is not None else PAPER_REGION
    repro = reproduce_paper(
        region,
        cycles=args.cycles,
        orientation=args.orientation,
        r_max=args.r_max,
        progress=_reporter(args),
        force_large=args.force_large,
        parallel=True,
    )

    def figures(out: Path) -> list[Path]:
        from repik.report.figures_paper import paper_figures

        controls = {k: (run.label, run.simulation) for k, run in repro.controls.items()}
        return paper_figures(controls, out, region=repro.region, parallel=True)

    _write(args, args.out, paper_results(repro), figures, paper_table(repro))
    return 0


def _run(args: argparse.Namespace) -> int:
    from repik.experiment import load_experiment, run_experiment
    from repik.report.table import run_table

    experiment = load_experiment(args.experiment)
    out_dir = _default_out(args, args.experiment, OUT_SUFFIXES["run"])
    result = run_experiment(experiment, progress=_reporter(args), force_large=args.force_large)

    def figures(out: Path) -> list[Path]:
        from repik.report.figures_run import experiment_figures

        return experiment_figures(result, out)

    def report() -> str:
        from repik.report.html_report import run_report

        return run_report(result)

    _write(args, out_dir, result.results_dict(), figures, run_table(result), report=report)
    if result.failures:
        names = ", ".join(repr(f.name) for f in result.failures)
        _fail(
            f"{len(result.failures)} control(s) failed ({names}); the others' results are written",
            EXIT_FAILED,
        )
        return EXIT_FAILED
    return 0


def _drift(args: argparse.Namespace) -> int:
    import numpy as np

    from repik.experiment import load_experiment
    from repik.experiment.drift import (
        HALF_WIDTH,
        check_drift_job,
        drift_map,
        load_starts,
        selected_controls,
    )
    from repik.experiment.drift_dask import check_cluster_options
    from repik.report.drift_store import STORE_NAME, STORE_STARTS, StoreSink
    from repik.report.output import staged_output
    from repik.report.table import drift_table

    _bounded("--cycles", args.cycles, MAX_CYCLES)
    _bounded("--starts", args.starts, MAX_STARTS)
    _bounded("--seed", args.seed, 2**63 - 1, minimum=0)
    _bounded("--chunk", args.chunk, MAX_STARTS)
    check_cluster_options(args.workers, args.scheduler)
    experiment = load_experiment(args.experiment)
    if args.cycles is not None:
        experiment = experiment.with_cycles(args.cycles)
    n = experiment.manipulator.n
    if len(set(args.joints)) != 2 or not all(1 <= j <= n for j in args.joints):
        raise InputError(f"--joints {args.joints[0]} {args.joints[1]}: need two joints of 1…{n}")
    if args.from_file is not None and args.box is not None:
        raise InputError("--box sets the box of drawn starts (--starts), not of --from-file")
    starts = None if args.from_file is None else load_starts(args.from_file, n)
    count = args.starts if starts is None else starts.shape[0]
    chosen = [c.name for c in selected_controls(experiment, args.control)]
    check_drift_job(experiment, count, len(chosen), force_large=args.force_large)
    out_dir = _default_out(args, args.experiment, OUT_SUFFIXES["drift"])
    store = args.zarr or count > STORE_STARTS
    with contextlib.ExitStack() as stack:
        dispatch = _dispatch(args, stack)
        stage = stack.enter_context(staged_output(out_dir, force=args.force)) if store else None
        names = chosen  # the order drift_map fills the store's rows in
        sink = None
        if stage is not None:
            sink = StoreSink(stage / STORE_NAME, names, count, experiment.cycles, n, args.chunk)
        result = drift_map(
            experiment,
            starts,
            count=args.starts or 1,
            seed=args.seed,
            mode=args.mode,
            half_width=HALF_WIDTH if args.box is None else _box(args.box),
            controls=args.control,
            progress=_reporter(args),
            force_large=args.force_large,
            chunk=args.chunk,
            dispatch=dispatch,
            sink=sink,
        )
        data = result.results_dict()

        def npz() -> bytes:
            buffer = io.BytesIO()
            np.savez_compressed(buffer, allow_pickle=False, **result.arrays())
            return buffer.getvalue()

        def files(out: Path) -> list[Path]:
            from concurrent.futures import ThreadPoolExecutor

            # drift.npz compresses (zlib, without the GIL) on a thread while the figures draw
            with ThreadPoolExecutor(1) as pool:
                packed = None
                if isinstance(sink, StoreSink):
                    sink.finish(result)
                else:
                    packed = pool.submit(npz)
                others: list[Path] = []
                if args.report:
                    from repik.report.html_report import REPORT_NAME, drift_report

                    others.append(write_file(out / REPORT_NAME, drift_report(result)))
                if not args.no_figures:
                    from repik.report.figures_drift import drift_figures

                    _reporter(args)("drawing figures")
                    others += drift_figures(result, out, joints=[j - 1 for j in args.joints])
                if packed is None:
                    return [out / STORE_NAME, *others]
                return [write_file(out / "drift.npz", packed.result()), *others]

        if stage is None:
            _write(args, out_dir, data, files, drift_table(result), always=True)
            return 0
        written = _write_into(args, stage, data, files, always=True)
    _report(args, out_dir, data, drift_table(result), written)
    return 0


def _dispatch(args: argparse.Namespace, stack: contextlib.ExitStack) -> Any:
    """The cluster's dispatch of drift-map blocks (``--workers``, ``--scheduler``), open
    until ``stack`` closes, or ``None`` for in process."""
    if args.workers is None and args.scheduler is None:
        return None
    from repik.experiment.drift_dask import cluster_dispatch

    return cluster_dispatch(_client(args, args.workers, stack))


def _client(args: argparse.Namespace, workers: int | None, stack: contextlib.ExitStack) -> Any:
    """A Dask client on ``--scheduler``, or on a local cluster of ``workers`` processes,
    open until ``stack`` closes."""
    from repik.experiment.drift_dask import cluster

    say = _reporter(args)
    if args.scheduler is None:
        say(f"starting a local Dask cluster of {workers} worker process(es)")
    else:
        say(f"connecting to the Dask scheduler at {args.scheduler}")
    return stack.enter_context(
        cluster(workers if args.scheduler is None else None, args.scheduler)
    )


def _add_design(commands: argparse._SubParsersAction[_Command]) -> None:
    _add_file_command(
        commands,
        "design",
        "design",
        "DESIGN.toml",
        "design file",
        help="design the repeatable inverse nearest to a desired one (TOML design file)",
        description=(
            "Minimise ∫‖G_r − G_d‖² over the region for v = Σ a_i ∇h_i in the file's basis, "
            "certify the algorithmic-singularity margin, verify (baselines, Lie bracket, "
            'drift) and write design.json (usable as inverse = "design" in experiment '
            "files) and figures."
        ),
        handler=_design,
    )


def _design(args: argparse.Namespace) -> int:
    from repik.experiment.design_document import design_document
    from repik.experiment.design_file import load_design_spec, run_design
    from repik.report.table import design_table

    spec = load_design_spec(args.design)
    out_dir = _default_out(args, args.design, OUT_SUFFIXES["design"])
    run = run_design(spec, progress=_reporter(args), force_large=args.force_large)

    def figures(out: Path) -> list[Path]:
        from repik.report.figures_design import design_figures

        return design_figures(run, out)

    def report() -> str:
        from repik.report.html_report import design_report

        return design_report(run)

    _write(
        args,
        out_dir,
        design_document(run),
        figures,
        design_table(run),
        "design.json",
        report=report,
    )
    return 0


def _add_check(commands: argparse._SubParsersAction[_Command]) -> None:
    _add_file_command(
        commands,
        "check",
        "check",
        "CHECK.toml",
        "check file",
        help="repeatability report of any inverse over a region (TOML check file)",
        description=(
            "Test the Lie bracket condition of the file's inverse at sample points of its "
            "region (residual statistics, worst points, verdict), measure its drift per "
            "cycle on a small circle, and write results.json and figures."
        ),
        handler=_check,
    )


def _check(args: argparse.Namespace) -> int:
    from repik.experiment.check import load_check, run_check
    from repik.report.table import check_table

    spec = load_check(args.check)
    out_dir = _default_out(args, args.check, OUT_SUFFIXES["check"])
    report = run_check(
        spec,
        progress=_reporter(args),
        residual_map=not args.no_figures or args.report,  # figures or the page draw it
        force_large=args.force_large,
    )

    def figures(out: Path) -> list[Path]:
        from repik.report.figures_check import check_figures

        return check_figures(report, out)

    def page() -> str:
        from repik.report.html_report import check_report

        return check_report(report)

    _write(args, out_dir, report.results_dict(), figures, check_table(report), report=page)
    return 0


def _add_sweep(commands: argparse._SubParsersAction[_Command]) -> None:
    sub = commands.add_parser(
        "sweep",
        help="a design, experiment or check file over a grid of overrides, on Dask",
        description=(
            "Run the base file of SWEEP.toml once per point of its [grid] (the product of "
            "value lists) or [[point]] tables of dotted-key overrides, one Dask task per "
            "point; each point writes its usual folder under OUT/points/<id>/ and a "
            "checksum manifest; then write sweep.csv, sweep.json and figures of the "
            "headline numbers against each swept key. A rerun keeps the complete points."
        ),
        epilog=SWEEP_EXAMPLE,
        formatter_class=_Help,
    )
    sub.deferred.append(_sweep_options)


def _sweep_options(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("sweep", metavar="SWEEP.toml", help="sweep file")
    _add_workers(sub, "the points", "one per CPU of this machine")
    _common(sub, None, command="sweep", results="sweep.json")
    sub.add_argument(
        "--no-point-figures", action="store_true", help="skip each point's own figures"
    )
    _force_large(sub, "run points whose estimated memory exceeds the free memory")
    sub.set_defaults(handler=_sweep)


SWEEP_EXAMPLE = """a sweep file (keys: dotted paths into the base file; list items count from 1):

base = "ppr_design.toml"           # a design, experiment or check file, relative to this file
[grid]                             # the product of these lists; or [[point]] tables
"basis[2].degree" = [3, 5, 7]
"margin.epsilon" = [0.05, 0.1]
# "region.half_width" = [0.1, 0.2] # the box [region] as its centre ± this, per joint or all
"""


def _sweep(args: argparse.Namespace) -> int:
    import os

    from repik.experiment.drift_dask import check_cluster_options
    from repik.experiment.sweep_file import load_sweep
    from repik.report.results import dumps
    from repik.report.sweep import remaining, run_sweep
    from repik.report.sweep_summary import summary_csv, summary_document

    check_cluster_options(args.workers, args.scheduler)
    spec = load_sweep(args.sweep)  # the whole sweep is checked before any task runs
    out_dir = _default_out(args, args.sweep, OUT_SUFFIXES["sweep"])
    workers = args.workers or min(os.cpu_count() or 1, max(1, len(spec.points)))
    with contextlib.ExitStack() as stack:
        client = _client(args, workers, stack) if remaining(spec, out_dir) else None
        result = run_sweep(
            spec,
            out_dir,
            client=client,
            figures=not args.no_figures,
            point_figures=not (args.no_figures or args.no_point_figures),
            force=args.force,
            force_large=args.force_large,
            progress=_reporter(args),
        )
    if args.json:
        sys.stdout.write(dumps(summary_document(spec, result.rows)))
    elif not args.quiet:
        sys.stdout.write(summary_csv(spec, result.rows))
        print(
            f"wrote {len(result.files)} file(s) and {len(spec.points)} point folder(s) to "
            f"{Path(out_dir)}/"
        )
    if result.failed:
        _fail(
            f"{len(result.failed)} of {len(result.rows)} point(s) failed; their errors are in "
            "sweep.json, the others' results are written",
            EXIT_FAILED,
        )
        return EXIT_FAILED
    return 0


def _write(
    args: argparse.Namespace,
    out_dir: str | Path,
    data: dict[str, Any],
    figures: Callable[[Path], list[Path]],
    table: str,
    name: str = "results.json",
    *,
    always: bool = False,
    report: Callable[[], str] | None = None,
) -> None:
    """Write ``data`` as ``name`` and the files of ``figures`` (called unless
    ``--no-figures``, or ``always``), and under ``--report`` the page of ``report`` as
    ``report.html``, into ``out_dir`` all at once (staged: nothing is written there if
    one of them fails), then print what was asked."""
    from repik.report.html_report import REPORT_NAME
    from repik.report.output import staged_output

    with staged_output(out_dir, force=args.force) as stage:
        written = _write_into(args, stage, data, figures, name, always=always)
        if report is not None and getattr(args, "report", False):
            _reporter(args)("writing the interactive report")
            written.append(write_file(stage / REPORT_NAME, report()))
    _report(args, out_dir, data, table, written)


def _write_into(
    args: argparse.Namespace,
    stage: Path,
    data: dict[str, Any],
    figures: Callable[[Path], list[Path]],
    name: str = "results.json",
    *,
    always: bool = False,
) -> list[Path]:
    """Write ``data`` and the files of ``figures`` into the staging folder ``stage``."""
    from repik.report.results import dumps

    written = [write_file(stage / name, dumps(data))]
    if always or not args.no_figures:
        if not always:
            _reporter(args)("drawing figures")
        written += figures(stage)
    return written


def _report(
    args: argparse.Namespace,
    out_dir: str | Path,
    data: dict[str, Any],
    table: str,
    written: list[Path],
) -> None:
    """Print ``data`` (``--json``), or the table and what was written (unless ``--quiet``)."""
    from repik.report.results import dumps

    if args.json:
        sys.stdout.write(dumps(data))
    elif not args.quiet:
        print(table)
        print(f"wrote {len(written)} file(s) to {Path(out_dir)}/")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
