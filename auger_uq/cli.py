"""Command line interface: ``auger-uq <subcommand> ...``.

One function builds the parser (:func:`build_parser`), each subcommand adds its
own sub-parser (``_add_<name>_parser``) and has one handler (``cmd_<name>``)
that takes the parsed namespace and returns the exit status. A new subcommand is
one more ``_add_..._parser`` call in :func:`build_parser` plus its handler.

Exit status: 0 when the model was evaluated (whatever its ``status``: a model
evaluation outside the model's domain is a result, reported in the output),
2 for bad input or an output that cannot be written (one line on stderr naming the
parameter and its valid range, or the path, never a traceback; a closed or full stdout
too), 130 for Ctrl-C and 143 for SIGTERM (handled alike), 141 for a broken pipe on
stdout (quiet, as Unix tools killed by SIGPIPE). See docs/limits.md.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import re
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from auger_uq._base.atomic import OutputError
from auger_uq._base.interrupt import install_sigterm, terminated
from auger_uq.model.params import (
    FRICTION_LAWS,
    G_EARTH,
    SOIL_NAMES,
    Drive,
    Geometry,
    InputError,
    Soil,
)
from auger_uq.scenario.scene import (
    DRILL_RANGES,
    SENSIBLE,
    SOIL_RANGES,
    resolve_drill,
    resolve_soil,
    sensible_text,
)

if TYPE_CHECKING:  # the solver imports numba, whose settings main() checks first
    from auger_uq.model.solver import Solution

PROG = "auger-uq"

SOLVE_KEYS: tuple[str, ...] = (
    "zeta",
    "zeta_steady",
    "theta_steady_deg",
    "theta_end_deg",
    "u_i_over_v_end",
    "status",
)
"""Keys of ``auger-uq solve --json`` output, in order."""

CLI_MAX_SECONDS = 5.0
"""Default wall-clock budget of ``auger-uq solve`` [s]. Some drives make the reference
solver (rtol 1e-10) crawl: rpm 1e-9, gamma 1.0000001, or gamma 1000 with mu(I) ran for
about a minute before the library's 120 s budget or 2e6 evaluations stopped them. Here
they end with status step_budget and a one-line note on stderr; ``--max-seconds``
raises the budget."""

# Soil field -> command-line option, to name the option in error messages.
_SOIL_OPTIONS: dict[str, str] = {
    "rho": "--rho",
    "mu_s": "--mu-s",
    "mu_0": "--mu-0",
    "mu_2": "--mu-2",
    "eta": "--eta",
    "I_0": "--I-0",
    "n_band": "--n-band",
    "repose_deg": "--repose-deg",
    "psi": "--psi",
    "gamma": "--gamma",
    "rpm": "--rpm",
    "gravity": "--gravity",
    "depth": "--depth",
    "r_i": "--r-i",
    "r_o": "--r-o",
    "pitch": "--pitch",
}


class _UsageError(Exception):
    """A command-line usage error (bad option, bad value); exit status 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit status 2.

    argparse's default prints the whole usage block; here :meth:`error` raises
    :class:`_UsageError`, which :func:`main` turns into one line. Sub-parsers
    inherit this class (``add_subparsers`` uses the parent's class).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse (3.11) takes "-1e-4" for an option flag, which would hide the range check
        # of e.g. "--eta -1e-4"; recognise signed decimals with exponents as values.
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf$")

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{self.prog}: error: {message}")


def _number(valid: str) -> Callable[[str], float]:
    """argparse ``type`` for a finite float; ``valid`` names the range in the error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number {valid}, got {text!r}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number {valid}, got {text!r}")
        return value

    return parse


def _positive(key: str) -> Callable[[str], float]:
    """argparse ``type`` for a positive quantity in its sensible range
    (:data:`auger_uq.scenario.scene.SENSIBLE`)."""
    lo, hi, _ = SENSIBLE[key]
    finite = _number(sensible_text(key))

    def parse(text: str) -> float:
        value = finite(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be {sensible_text(key)}, got {text!r}")
        return value

    return parse


MAX_SECONDS_RANGE = (1e-3, 1e6)
"""Wall-clock budget of the single solve [s] (--max-seconds)."""


def _max_seconds(text: str) -> float:
    lo, hi = MAX_SECONDS_RANGE
    value = _number("> 0")(text)
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"must be > 0 s, in [{lo:g}, {hi:g}], got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``auger-uq`` parser with one sub-parser per subcommand."""
    parser = _Parser(
        prog=PROG,
        description="Sampling efficiency of auger drilling (Feng et al., J. Fluid Mech. 2022).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_solve_parser(sub)
    _add_run_parser(sub)
    return parser


def _add_run_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "run",
        help="run study files (TOML) and write datasets, figures and reports",
        description="Run each study file: DIR/NAME.nc, DIR/NAME/*.png, DIR/NAME/report.md, "
        "and DIR/README.md rebuilt from every study's summary. Model evaluations are "
        "checkpointed chunk by chunk under DIR/.checkpoints/NAME/ (removed on success); "
        "--resume reuses them after an interruption.",
    )
    p.add_argument("studies", nargs="+", metavar="STUDY.toml", help="study file(s)")
    p.add_argument("--out", default="runs", metavar="DIR",
                   help="output directory (default runs/, untracked; the committed results/ "
                   "are regenerated with --out results)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes, 0 to 256 (default: the study's [run] workers, "
                   "else 0 = in-process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running dask.distributed scheduler, e.g. "
                   "tcp://10.0.0.5:8786 (default: the study's [run] scheduler)")
    p.add_argument("--chunk-size", dest="chunk_size", type=int, default=None, metavar="ROWS",
                   help="design rows per model call, 1 to 100000 (default: the study's [run] "
                   "chunk_size, else 64)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the chunks checkpointed by an interrupted run of the same study "
                   "into the same DIR; only the others are evaluated")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=cmd_run)
    return p


def cmd_run(args: argparse.Namespace) -> int:
    """Handler of ``auger-uq run``: validate every study file first, then run them."""
    import dataclasses
    import time

    # imported here: the study machinery brings xarray and the UQ engine, which
    # `auger-uq --help` and `auger-uq solve` do not need (a small fixed start cost)
    from auger_uq.run.budget import check_memory
    from auger_uq.run.pipeline import (
        StudyInterrupted,
        check_outputs,
        check_study,
        checkpoint_dir,
        run_study,
    )
    from auger_uq.spec.study_file import check_scheduler_address, load_study

    if args.workers is not None and not 0 <= args.workers <= 256:
        raise InputError(f"--workers: must be an integer in [0, 256], got {args.workers}")
    if args.chunk_size is not None and not 1 <= args.chunk_size <= 100_000:
        raise InputError(f"--chunk-size: must be an integer in [1, 100000], got "
                         f"{args.chunk_size}")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler, "--scheduler")
    if not args.out.strip():
        raise InputError(f"--out: must be a directory path, got {args.out!r}")
    configs = [load_study(path) for path in args.studies]
    if args.chunk_size is not None:
        configs = [dataclasses.replace(c, chunk_size=args.chunk_size) for c in configs]
    names = [c.name for c in configs]
    for config in configs:
        if names.count(config.name) > 1:
            raise InputError(f"{config.path}: [study] name: {config.name!r} is the name of "
                             "another study of this run (valid: distinct names, one output each)")
        check_study(config)
        check_outputs(config, args.out)
        check_memory(config, None if args.scheduler else args.workers)
    done: list[str] = []
    for config in configs:
        t0 = time.perf_counter()
        ckpt = checkpoint_dir(config, args.out)
        try:
            summary = run_study(config, args.out, progress=False if args.no_progress else None,
                                workers=args.workers, scheduler=args.scheduler,
                                resume=args.resume)
        except StudyInterrupted:
            print(f"{PROG} run: interrupted: {config.name} written ({args.out}/{config.name}.nc, "
                  f"{args.out}/{config.name}/){_not_run(configs, config)}", file=sys.stderr)
            return 130
        except (KeyboardInterrupt, SystemError) as err:
            if not _interrupted(err):
                raise
            print(f"{PROG} run: interrupted: {config.name} not written{_written(done)}; the "
                  f"chunks evaluated so far are in {ckpt}: run again with --resume to reuse "
                  "them", file=sys.stderr)
            return 130
        except OutputError as err:
            kept = (f"; the chunks evaluated are kept in {ckpt}: run again with --resume to "
                    "reuse them" if ckpt.is_dir() else "")
            print(f"{PROG} run: error: {config.name} not written: {str(err).splitlines()[0]}"
                  f"{kept}", file=sys.stderr)
            return 2
        done.append(config.name)
        chunks = ""
        if "chunks_evaluated" in summary:
            chunks = (f"; {summary['chunks_evaluated']} chunks evaluated, "
                      f"{summary['chunks_from_checkpoint']} from checkpoints")
        print(f"{config.name}: {args.out}/{config.name}.nc, {args.out}/{config.name}/ "
              f"({time.perf_counter() - t0:.1f} s{chunks})")
    return 0


def _written(done: list[str]) -> str:
    return f" (written before it: {', '.join(done)})" if done else ""


def _not_run(configs: list, config) -> str:
    after = [c.name for c in configs[configs.index(config) + 1:]]
    return f"; not run: {', '.join(after)}" if after else ""


def _interrupted(err: BaseException) -> bool:
    """Is ``err`` a Ctrl-C? (numba's compiled code re-raises it as a chained SystemError)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def _add_solve_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "solve",
        help="solve the transient model for one drive and soil",
        description="Integrate the transient model to the target depth and print zeta, "
        "the steady-state prediction zeta_s (eq. (5.14)) and the status.",
    )
    one = p.add_argument_group("single solve")
    one.add_argument("--soil", choices=SOIL_NAMES,
                     help="Table 1 soil preset; without it every soil value below is required")
    one.add_argument("--gamma", type=_number("> 1"),
                     help="speed ratio omega b / (2 pi v) (eq. (2.3)), > 1 (required)")
    one.add_argument("--rpm", type=_positive("rpm"), default=120.0,
                     help="rotation rate [rev/min] (default 120)")
    p.add_argument("--friction", choices=FRICTION_LAWS, default="mu_i",
                   help="mu(I) along the channel or constant mu = mu_s (default mu_i)")
    p.add_argument("--gravity", type=_positive("gravity"), default=G_EARTH,
                   help=f"gravity [m/s^2] (default {G_EARTH}; Moon 1.62, Mars 3.71)")
    p.add_argument("--depth", type=_positive("depth"), default=1.0,
                   help="target depth H [m] (default 1.0)")
    soil = p.add_argument_group(
        "soil (with --soil: overrides of the preset's Table 1 values; without --soil: all "
        "required, mu_s or --repose-deg; the rule of a study's [soil] table)")
    soil.add_argument("--rho", type=_number("> 0"), help="bulk density [kg/m^3], > 0")
    soil.add_argument("--mu-s", dest="mu_s", type=_number("> 0"),
                      help="static friction coefficient of mu(I), > 0; with --repose-deg "
                      "within tan(repose +- 1 deg)")
    soil.add_argument("--repose-deg", dest="repose_deg", type=_number("in (1, 89) deg"),
                      help="angle of repose phi [deg], in (1, 89); mu_s = tan(phi) unless "
                      "--mu-s is given")
    soil.add_argument("--mu-0", dest="mu_0", type=_number("> 0"),
                      help="grain-wall friction coefficient, > 0")
    soil.add_argument("--mu-2", dest="mu_2", type=_number(">= mu_s"),
                      help="limiting friction coefficient of mu(I), >= mu_s")
    soil.add_argument("--eta", type=_number("in (0, r_o - r_i) m, (0, 0.002) on the paper's drill"),
                      help="flowing-layer thickness [m], in (0, groove depth r_o - r_i; "
                      "0.002 on the paper's drill)")
    soil.add_argument("--I-0", "--i-0", dest="I_0", type=_number("> 0"),
                      help="inertial-number scale of mu(I), > 0")
    soil.add_argument("--n-band", dest="n_band", type=_number("> 0"),
                      help="shear-band thickness N in grain diameters, > 0 (Table 1: 10)")
    soil.add_argument("--psi", type=_number("in (0, 1)"),
                      help="packing fraction, in (0, 1) (enters only the paper's I_0 formula, "
                      "not the solve; required without --soil, as in a [soil] table)")
    drill = p.add_argument_group("drill (default: the paper's, section 2)")
    drill.add_argument("--r-i", dest="r_i", type=_number("> 0"), default=Geometry.r_i,
                       help=f"coring-tube radius [m], > 0 (default {Geometry.r_i})")
    drill.add_argument("--r-o", dest="r_o", type=_number("> r_i"), default=Geometry.r_o,
                       help=f"auger flight radius [m], > r_i (default {Geometry.r_o})")
    drill.add_argument("--pitch", type=_number("> 0"), default=Geometry.pitch,
                       help=f"flight pitch b [m], > 0 (default {Geometry.pitch}); gamma is "
                       "omega b / (2 pi v) with this b")
    p.add_argument("--max-seconds", dest="max_seconds", type=_max_seconds,
                   default=CLI_MAX_SECONDS,
                   help="wall-clock budget of the single solve [s], > 0 (default "
                   f"{CLI_MAX_SECONDS:g}); beyond it the status is step_budget")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object with keys " + ", ".join(SOLVE_KEYS))
    many = p.add_argument_group("batch solve (compiled batch solver)")
    many.add_argument("--batch", metavar="IN.csv",
                      help="CSV with a 'gamma' column and optional soil, rpm, gravity, depth, "
                      "mu_s, mu_0, mu_2, eta, I_0, rho, n_band, repose_deg, psi, r_i, r_o, "
                      "pitch columns, and columns of your own named x_...; one sample per "
                      "row; a regular file of at most 256 MiB (docs/limits.md)")
    many.add_argument("--out", metavar="OUT.csv",
                      help="output CSV: the input columns plus zeta, zeta_steady, status, "
                      "reason")
    p.set_defaults(handler=cmd_solve)
    return p


def _require(args: argparse.Namespace, *names: str) -> None:
    missing = [f"--{n.replace('_', '-')}" for n in names if getattr(args, n) is None]
    if missing:
        raise _UsageError(f"{PROG} {args.command}: error: the following arguments are "
                          f"required: {', '.join(missing)}")


def solution_record(sol: Solution) -> dict[str, float | str | None]:
    """The ``solve`` output as a dict with keys :data:`SOLVE_KEYS` (NaN -> None)."""

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    return {
        "zeta": num(sol.zeta),
        "zeta_steady": num(sol.zeta_steady),
        "theta_steady_deg": num(math.degrees(sol.theta_steady)),
        "theta_end_deg": num(math.degrees(sol.theta_end)),
        "u_i_over_v_end": num(sol.u_i_over_v_end),
        "status": sol.status.name.lower(),
    }


def scene_of(args: argparse.Namespace) -> tuple[Geometry, Soil]:
    """The drill and the soil of ``auger-uq solve``'s options, by the rule of a study's
    [drill] and [soil] tables (:func:`auger_uq.scenario.scene.resolve_drill`,
    :func:`~auger_uq.scenario.scene.resolve_soil`).

    Raises
    ------
    InputError
        :class:`~auger_uq.scenario.scene.SceneError` naming the first bad or missing value.
    """
    geometry = resolve_drill({k: getattr(args, k) for k in DRILL_RANGES})
    values = {k: getattr(args, k) for k in SOIL_RANGES if getattr(args, k) is not None}
    user = resolve_soil(values, base=args.soil or "", geometry=geometry, preset_key="--soil")
    return geometry, user.soil


def cmd_solve(args: argparse.Namespace) -> int:
    """Handler of ``auger-uq solve``."""
    from auger_uq.model.solver import SolverOptions, solve

    if args.batch is not None or args.out is not None:
        return _solve_batch(args)
    _require(args, "gamma")
    geometry, soil = scene_of(args)
    drive = Drive.from_gamma(args.gamma, rpm=args.rpm, pitch=geometry.pitch)
    if not args.max_seconds > 0.0:
        raise InputError(f"--max-seconds: must be > 0 s, got {args.max_seconds:g}")
    sol = solve(soil, drive, friction=args.friction, gravity=args.gravity, depth=args.depth,
                geometry=geometry, options=SolverOptions(max_seconds=args.max_seconds))
    record = solution_record(sol)
    if sol.status.name == "STEP_BUDGET":
        print(f"{PROG} solve: step_budget: stopped after {sol.n_rhs} right-hand sides in "
              f"--max-seconds {args.max_seconds:g} s (the solve is stiff or slow at this "
              "drive; raise --max-seconds to continue)", file=sys.stderr)
    if args.json:
        print(json.dumps(record, allow_nan=False))
    else:
        width = max(map(len, SOLVE_KEYS))
        for key, value in record.items():
            text = "nan" if value is None else value if isinstance(value, str) else f"{value:.10g}"
            print(f"{key:<{width}}  {text}")
    return 0


def _solve_batch(args: argparse.Namespace) -> int:
    _require(args, "batch", "out")
    from auger_uq.run.tables import solve_csv

    try:
        counts = solve_csv(args.batch, args.out, friction=args.friction)
    except (KeyboardInterrupt, SystemError) as err:
        if not _interrupted(err):
            raise
        print(f"{PROG} solve: interrupted: {args.out} not written", file=sys.stderr)
        return 130
    total = sum(counts.values())
    summary = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    print(f"{total} rows -> {args.out} ({summary})")
    return 0


def _input_error_line(command: str | None, err: InputError) -> str:
    """One line for an :class:`InputError`, naming the command-line option too."""
    message = str(err).splitlines()[0] if str(err) else "invalid input"
    field = message.split(" ", 1)[0]
    option = _SOIL_OPTIONS.get(field)
    where = f"{PROG} {command}" if command else PROG
    return f"{where}: error: {option}: {message}" if option else f"{where}: error: {message}"


NUMBA_THREADS_MAX = 1024
"""Largest ``NUMBA_NUM_THREADS`` accepted (numba starts that many threads)."""

EXIT_BROKEN_PIPE = 141
"""Exit status after a broken pipe on stdout: 128 + SIGPIPE, what a shell shows for a Unix
tool that SIGPIPE ended."""


def check_environment() -> None:
    """Refuse environment settings that would fail deep inside a library.

    Raises
    ------
    InputError
        ``NUMBA_NUM_THREADS`` set but not an integer in [1, :data:`NUMBA_THREADS_MAX`]
        (numba raises ``ValueError`` on import for 0, starts 10^5 threads for 10^5).
    """
    text = os.environ.get("NUMBA_NUM_THREADS")
    if text is None:
        return
    try:
        value = int(text.strip())
    except ValueError:
        value = 0
    if not 1 <= value <= NUMBA_THREADS_MAX:
        raise InputError(f"NUMBA_NUM_THREADS: must be an integer in [1, {NUMBA_THREADS_MAX}] "
                         f"(threads of numba's parallel solvers), got {text!r}")


def _quiet_stdout() -> None:
    """Point file descriptor 1 at /dev/null, so that the interpreter's last flush of a
    broken or full stdout neither fails nor prints."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, AttributeError, ValueError):
        pass


def _run_handler(args: argparse.Namespace) -> int:
    """The subcommand's handler, its stdout flushed: write errors of stdout as statuses."""
    where = f"{PROG} {args.command}"
    try:
        rc = int(args.handler(args))
        sys.stdout.flush()
    except BrokenPipeError:  # the reader is gone (| head): quiet, not 0
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as err:
        if err.filename is not None or err.errno not in (errno.ENOSPC, errno.EIO,
                                                         errno.EBADF, errno.EDQUOT):
            raise  # not a write to stdout
        _quiet_stdout()
        print(f"{where}: error: cannot write to stdout: {err.strerror or err} (the printed "
              "result is lost)", file=sys.stderr)
        return 2
    return 143 if rc == 130 and terminated() else rc


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``auger-uq``; returns the exit status (0 ok, 2 bad input, see the
    module's docstring)."""
    parser = build_parser()
    command: str | None = None
    try:
        install_sigterm()
        check_environment()
        args = parser.parse_args(argv)
        command = args.command
        if sys.stdout is None:  # started with stdout closed (>&-): the result would be lost
            raise InputError("stdout is closed: the result printed there would be lost "
                             "(valid: stdout open, e.g. >/dev/null to discard it)")
        return _run_handler(args)
    except _UsageError as err:
        print(str(err).splitlines()[0], file=sys.stderr)
        return 2
    except InputError as err:
        print(_input_error_line(command, err), file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM before or after the work
        where = f"{PROG} {command}" if command else PROG
        print(f"{where}: interrupted before any result was written", file=sys.stderr)
        return 143 if terminated() else 130
    except SystemExit as exc:  # --help prints and exits through argparse
        return exc.code if isinstance(exc.code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
