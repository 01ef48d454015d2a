"""Probe of issues 13 and 22: hostile study files, CLI solves, CSV files and output targets.

Every case runs the real command (``python -m auger_uq.cli``) in a fresh directory that
also holds a sentinel file and whatever the case puts in the way, and is classified:

- ``clean``: exit 0 with the complete result set, or exit 2 with one line on stderr,
  no traceback and nothing new written (checkpoints kept after a failure past the
  work are allowed: that is what ``--resume`` reads);
- ``crash``: any other exit status (a signal, 1), a traceback, more than one line on
  stderr, no exit within the time limit (a hang), or files left behind on an error;
- ``lost``: a file that existed before the command was changed or removed (but those of
  the result set the case replaces), a result lost with exit 0, or a file of a replaced
  result set that survives in the new one.

Issue 22 added the cases of :func:`cases_round2`: the output directory on a small tmpfs
(root only: skipped otherwise), stdout closed, a broken pipe or a full device, inputs that
never end (FIFOs, devices, huge files), subnormal numbers, typos of CSV columns, memory of
every kind, SIGTERM, strict JSON in ``summary.json`` and names long in bytes.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/probe_hardening.py [--only WORD] [-v]

It prints one line per case that is not clean and the counts ``tried / clean / crash /
lost``; the servers it connects to are started here, on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import http.server
import os
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 120.0

TINY = """\
[study]
name = "p"
kind = "uq"
seed = 3
[model]
soil = "I"
friction = "constant"
[gamma]
values = [2.0, 8.0]
[sobol]
n_base = 16
replicates = 10
[pce]
max_degree = 2
"""

SETUP = Callable[[Path], list[str]]
"""Prepares the case directory, returns the command-line arguments after ``auger-uq``."""


@dataclass
class Case:
    family: str
    name: str
    setup: SETUP
    outputs: tuple[str, ...] = ()
    """Files a successful run must leave (relative to the case directory)."""
    env: dict[str, str] = field(default_factory=dict)
    stdout: str = "pipe"
    """``pipe`` (captured), ``closed`` (``>&-``), ``broken`` (``| true``), ``full``
    (``>/dev/full``)."""
    tmpfs: str = ""
    """Size of a tmpfs mounted on ``out`` before the run (e.g. ``24k``; root only)."""
    replaces: tuple[str, ...] = ()
    """Paths (prefixes) of a result set the case replaces: their change is not a loss."""
    gone: tuple[str, ...] = ()
    """Files of a replaced result set that must not survive a successful run."""
    sigterm_on: str = ""
    """Send SIGTERM once this path exists (the work has started)."""
    refuse: bool = False
    """The input must be refused (exit 2): an exit 0 is a silently wrong answer (a crash)."""


def snapshot(root: Path) -> dict[str, tuple]:
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            s = os.lstat(p)
            if stat.S_ISREG(s.st_mode):
                out[str(p.relative_to(root))] = ("f", hashlib.sha256(p.read_bytes()).hexdigest())
            else:
                out[str(p.relative_to(root))] = (stat.S_IFMT(s.st_mode),)
    return out


def study(text: str = TINY, **replace: str) -> SETUP:
    """A run of the tiny study with ``old=new`` text replacements (keys are ignored)."""

    def setup(d: Path) -> list[str]:
        t = text
        for pair in replace.values():
            old, new = pair.split("=>")
            t = t.replace(old, new)
        (d / "p.toml").write_text(t)
        return ["run", "p.toml", "--out", "out", "--no-progress"]

    return setup


def with_extra(extra: str) -> SETUP:
    return study(TINY + extra)


def run_into(prepare: Callable[[Path], None], *flags: str, out: str = "out") -> SETUP:
    def setup(d: Path) -> list[str]:
        (d / "p.toml").write_text(TINY)
        prepare(d)
        return ["run", "p.toml", "--out", out, "--no-progress", *flags]

    return setup


def csv_case(text: str | bytes, *, out: str = "o.csv",
             prepare: Callable[[Path], None] | None = None) -> SETUP:
    def setup(d: Path) -> list[str]:
        data = text.encode() if isinstance(text, str) else text
        (d / "in.csv").write_bytes(data)
        if prepare:
            prepare(d)
        return ["solve", "--batch", "in.csv", "--out", out]

    return setup


def solve_args(*args: str) -> SETUP:
    return lambda d: ["solve", "--soil", "II", *args]


# --- servers that are no scheduler -------------------------------------------------------

@contextlib.contextmanager
def servers() -> Iterator[dict[str, int]]:
    http_srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                               http.server.BaseHTTPRequestHandler)
    threading.Thread(target=http_srv.serve_forever, daemon=True).start()
    raw = socket.socket()
    raw.bind(("127.0.0.1", 0))
    raw.listen()

    def serve() -> None:
        while True:
            try:
                conn, _ = raw.accept()
            except OSError:
                return
            with conn:
                with contextlib.suppress(OSError):
                    conn.sendall(os.urandom(64))

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield {"http": http_srv.server_address[1], "garbage": raw.getsockname()[1]}
    finally:
        http_srv.shutdown()
        raw.close()


def cases(ports: dict[str, int]) -> list[Case]:
    big = "1" + "0" * 400
    out_set = ("out/p.nc", "out/p/report.md", "out/p/summary.json", "out/README.md")
    c: list[Case] = []
    add = c.append
    # study files: values
    for label, rep in {
        "seed 2^64": "seed = 3=>seed = 18446744073709551616",
        "seed 2^63": "seed = 3=>seed = 9223372036854775808",
        "seed -1": "seed = 3=>seed = -1",
        "gamma 400 digits": f"values = [2.0, 8.0]=>values = [2.0, {big}]",
        "duplicate gammas": "values = [2.0, 8.0]=>values = [2.0, 2.0, 8.0]",
        "gamma grid rounding to duplicates":
            "values = [2.0, 8.0]=>min = 2.0\nmax = 2.00001\nn = 1000",
        "gamma empty": "values = [2.0, 8.0]=>values = []",
        "gamma 1": "values = [2.0, 8.0]=>values = [1.0, 2.0]",
        "gamma string": "values = [2.0, 8.0]=>values = [2.0, \"8\"]",
        "gamma inf": "values = [2.0, 8.0]=>values = [2.0, inf]",
        "gamma nan": "values = [2.0, 8.0]=>values = [2.0, nan]",
        "gravity 1e300": 'friction = "constant"=>friction = "constant"\ngravity = 1e300',
        "gravity 1e-300": 'friction = "constant"=>friction = "constant"\ngravity = 1e-300',
        "gravity nan": 'friction = "constant"=>friction = "constant"\ngravity = nan',
        "rpm 1e-300": 'friction = "constant"=>friction = "constant"\nrpm = 1e-300',
        "rpm 1e300": 'friction = "constant"=>friction = "constant"\nrpm = 1e300',
        "rpm 400 digits": f'friction = "constant"=>friction = "constant"\nrpm = {big}',
        "depth 1e-300": 'friction = "constant"=>friction = "constant"\ndepth = 1e-300',
        "n_base 2^16 x 1000 gammas": "values = [2.0, 8.0]=>min = 1.5\nmax = 100.0\nn = 1000",
        "pce n_samples 2^30": f"max_degree = 2=>max_degree = 2\nn_samples = {2**30}",
        "pce projection degree 12": "max_degree = 2=>max_degree = 12\nmethod = \"projection\"",
        "pce n_samples 3": "max_degree = 2=>max_degree = 2\nn_samples = 3",
        "replicates 400 digits": f"replicates = 10=>replicates = {big}",
        "name too long": 'name = "p"=>name = "' + "p" * 300 + '"',
        "name README": 'name = "p"=>name = "README"',
        "unknown key": "seed = 3=>seed = 3\ncolour = 1",
        "malformed": "[pce]=>[pce",
    }.items():
        if label == "n_base 2^16 x 1000 gammas":
            setup = study(a=rep, b="n_base = 16=>n_base = 65536")
        else:
            setup = study(a=rep)
        add(Case("study", label, setup))
    add(Case("study", "valid tiny", study(), out_set))
    add(Case("study", "valid seed 2^63-1", study(a="seed = 3=>seed = 9223372036854775807"),
             out_set))
    add(Case("study", "valid chunk_size 1", with_extra("[run]\nchunk_size = 1\n"), out_set))
    add(Case("study", "valid chunk_size 100000", with_extra("[run]\nchunk_size = 100000\n"),
             out_set))
    for label, value in {"empty": '""', "garbage": '"garbage"',
                         "http port": f'"tcp://127.0.0.1:{ports["http"]}"',
                         "random bytes port": f'"tcp://127.0.0.1:{ports["garbage"]}"',
                         "closed port": '"tcp://127.0.0.1:9"'}.items():
        add(Case("scheduler", f"[run] scheduler {label}",
                 with_extra(f"[run]\nscheduler = {value}\n"),
                 env={"AUGER_UQ_SCHEDULER_TIMEOUT": "3"}))
    for label, value in {"empty": "", "garbage": "garbage",
                         "http port": f"tcp://127.0.0.1:{ports['http']}",
                         "random bytes port": f"tcp://127.0.0.1:{ports['garbage']}"}.items():
        add(Case("scheduler", f"--scheduler {label}",
                 run_into(lambda d: None, "--scheduler", value),
                 env={"AUGER_UQ_SCHEDULER_TIMEOUT": "3"}))
    # other kinds
    add(Case("study", "transients speed 1e300", study(
        "[study]\nname = \"p\"\nkind = \"transients\"\n[transients]\n"
        "speeds_mm_per_min = [1e300]\n")))
    add(Case("study", "sweep duplicate rpms", study(
        "[study]\nname = \"p\"\nkind = \"sweep\"\n[sweep]\nrpms = [120.0, 120.0]\n")))
    # output targets of run
    readme = ("README.md", "# the project\n")

    def write(rel: str, text: str = "") -> Callable[[Path], None]:
        def prepare(d: Path) -> None:
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            (d / rel).write_text(text)
        return prepare

    def mkdir(rel: str) -> Callable[[Path], None]:
        return lambda d: (d / rel).mkdir(parents=True)

    def fifo(rel: str) -> Callable[[Path], None]:
        def prepare(d: Path) -> None:
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            os.mkfifo(d / rel)
        return prepare

    def device(rel: str) -> Callable[[Path], None]:
        """A copy of /dev/null's node in the case directory (never the real one: a tree
        that replaces its --out would replace /dev/null for the whole machine)."""
        def prepare(d: Path) -> None:
            try:
                os.mknod(d / rel, stat.S_IFCHR | 0o666, os.makedev(1, 3))
            except PermissionError:  # not root: a FIFO stands in for a special file
                os.mkfifo(d / rel)
        return prepare

    def symlink(rel: str, to: str) -> Callable[[Path], None]:
        def prepare(d: Path) -> None:
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            (d / to).write_text("precious")
            (d / rel).symlink_to(d / to)
        return prepare

    add(Case("out", "--out ''", run_into(write(*readme), out="")))
    add(Case("out", "--out . with the project README", run_into(write(*readme), out=".")))
    add(Case("out", "--out is a file", run_into(write("out", "x"))))
    add(Case("out", "--out a device", run_into(device("null"), out="null")))
    add(Case("out", "--out /proc/x", run_into(lambda d: None, out="/proc/x")))
    add(Case("out", "NAME.nc is a directory", run_into(mkdir("out/p.nc"))))
    add(Case("out", "NAME.nc is a FIFO", run_into(fifo("out/p.nc"))))
    add(Case("out", "NAME.nc is a symlink", run_into(symlink("out/p.nc", "keep.nc"))))
    add(Case("out", "README.md is a directory", run_into(mkdir("out/README.md"))))
    add(Case("out", ".checkpoints is a file", run_into(write("out/.checkpoints"))))
    add(Case("out", "NAME is a file", run_into(write("out/p"))))
    add(Case("out", "corrupt summary of another study",
             run_into(write("out/other/summary.json", '{"study": "ot'))))
    add(Case("out", "foreign README in --out", run_into(write("out/README.md", "# mine\n"))))
    add(Case("out", "--resume with nothing to resume", run_into(lambda d: None, "--resume"),
             out_set))
    add(Case("out", "--chunk-size 0", run_into(lambda d: None, "--chunk-size", "0")))
    add(Case("out", "--workers 300", run_into(lambda d: None, "--workers", "300")))
    # CSV files
    ok = ("o.csv",)
    for label, text in {
        "duplicate header": "gamma,gamma,rpm\n2,3,120\n",
        "zeta column": "gamma,zeta\n2,0.5\n",
        "status column": "gamma,status\n2,measured\n",
        "zeta_steady column": "gamma,zeta_steady\n2,0.5\n",
        "ragged row": "gamma,rpm\n2,120\n8,120,9\n",
        "unnamed column": "gamma,,rpm\n2,1,120\n",
        "empty": "",
        "header only": "gamma\n",
        "no gamma": "rpm\n120\n",
        "NUL byte": "gamma\n2\x00\n",
        "huge field": "gamma\n" + "9" * 200_000 + "\n",
    }.items():
        add(Case("csv", label, csv_case(text)))
    add(Case("csv", "not UTF-8", csv_case(b"gamma,soil\n2,\xff\n")))
    for label, text in {
        "BOM and spaced names": "\ufeff gamma , rpm \r\n2,120\r\n8,\r\n",
        "bad values become statuses": "gamma,soil,rpm\n1e400,II,1\nnan,III,\n-inf,I,x\n2,I,1e300\n",
        "extra columns kept": "gamma,id,note\n2,a,\"multi\nline\"\n",
        "blank trailing field": "gamma,rpm\n2,120,\n",
    }.items():
        add(Case("csv", f"valid: {label}", csv_case(text), ok))
    base = "gamma\n2\n"
    add(Case("csv", "--out FIFO", csv_case(base, out="f", prepare=fifo("f"))))
    add(Case("csv", "--out symlink", csv_case(base, out="l.csv",
                                              prepare=symlink("l.csv", "keep.txt"))))
    add(Case("csv", "--out a device", csv_case(base, out="null", prepare=device("null"))))
    add(Case("csv", "--out directory", csv_case(base, out="d", prepare=mkdir("d"))))
    add(Case("csv", "--out is the input", csv_case(base, out="in.csv")))
    add(Case("csv", "--out ''", csv_case(base, out="")))
    add(Case("csv", "--out /proc/x.csv", csv_case(base, out="/proc/x.csv")))
    add(Case("csv", "valid: --out in a new directory", csv_case(base, out="new/o.csv"),
             ("new/o.csv",)))
    # single solves (the solver-physics cases of the issue are someone else's: not here)
    for args in (["--gamma", "nan"], ["--gamma", "1e400"], ["--gamma", "4", "--depth", "1e300"],
                 ["--gamma", "4", "--depth", "1e-300"], ["--gamma", "4", "--rho", "1e300"],
                 ["--gamma", "4", "--eta", "1e-300"], ["--gamma", "4", "--mu-s", "1e300"],
                 ["--gamma", "4", "--mu-0", "1e-300"], ["--gamma", "4", "--I-0", "1e300"],
                 ["--gamma", "4", "--gravity", "1e300"], ["--gamma", "4", "--rpm", "1e300"],
                 ["--gamma", "4", "--mu-2", "0.1"], ["--gamma", "4", "--json"]):
        add(Case("solve", " ".join(args), solve_args(*args)))
    return c


SWEEP = ('[study]\nname = "p"\nkind = "sweep"\n[sweep]\nrpms = [120.0]\n[gamma]\n'
         'values = [2.0, 8.0]\n')
CALIBRATION = """\
[study]
name = "p"
kind = "calibration"
[data]
path = "m.csv"
[model]
soil = "II"
friction = "constant"
"""


def old_set(*extra: str) -> Callable[[Path], None]:
    """A result set of study ``p`` already in ``out``, with the files ``extra`` (a sweep's
    figures) that a uq set does not have."""
    def prepare(d: Path) -> None:
        (d / "out" / "p").mkdir(parents=True, exist_ok=True)
        (d / "out" / "p.nc").write_bytes(b"old dataset")
        for name in ("report.md", "summary.json", *extra):
            (d / "out" / "p" / name).write_text('{"study": "p", "kind": "sweep"}'
                                                if name == "summary.json" else "old")
    return prepare


def cases_round2() -> list[Case]:
    """The cases of issue 22 (none repeats :func:`cases`)."""
    out_set = ("out/p.nc", "out/p/report.md", "out/p/summary.json", "out/README.md")
    c: list[Case] = []
    add = c.append
    # 1. publication: the replaced set's files are gone
    add(Case("publish", "uq over a sweep set of the same name",
             run_into(old_set("unify.png", "zeta_gamma.png")), out_set,
             replaces=("out/p",), gone=("out/p/unify.png", "out/p/zeta_gamma.png")))
    # 4. full disk: --out on a small tmpfs, from a few blocks to the full set
    for size in ("4k", "24k", "120k", "400k", "700k", "1500k", "64m"):
        add(Case("disk", f"--out on a {size} tmpfs", run_into(lambda d: None),
                 out_set if size == "64m" else (), tmpfs=size))
    add(Case("disk", "batch --out on a 4k tmpfs",
             csv_case("gamma\n" + "2\n" * 2000, out="out/o.csv"), tmpfs="4k"))
    # 4. stdout closed, a broken pipe, a full device
    for mode in ("closed", "broken", "full"):
        add(Case("stdout", f"solve with stdout {mode}", solve_args("--gamma", "4"), stdout=mode))
        add(Case("stdout", f"solve --json with stdout {mode}",
                 solve_args("--gamma", "4", "--json"), stdout=mode))
        add(Case("stdout", f"batch with stdout {mode}", csv_case("gamma\n2\n"), stdout=mode))
        add(Case("stdout", f"run with stdout {mode}", study(), stdout=mode))
    # 7. SIGTERM during the work
    add(Case("signal", "SIGTERM during a run", study(a="n_base = 16=>n_base = 256"),
             sigterm_on="out/.checkpoints/p"))
    # 5. inputs that never end: devices, FIFOs, huge and NUL-holding files
    def fifo_input(name: str, argv: list[str]) -> SETUP:
        def setup(d: Path) -> list[str]:
            os.mkfifo(d / name)
            return argv
        return setup

    def sparse(name: str, size: int, argv: list[str], head: bytes = b"") -> SETUP:
        def setup(d: Path) -> list[str]:
            with open(d / name, "wb") as fh:
                fh.write(head)
                fh.truncate(size)
            return argv
        return setup

    add(Case("input", "run /dev/zero", lambda d: ["run", "/dev/zero", "--out", "out"]))
    add(Case("input", "solve --batch /dev/zero",
             lambda d: ["solve", "--batch", "/dev/zero", "--out", "o.csv"]))
    add(Case("input", "run a FIFO without a writer",
             fifo_input("p.toml", ["run", "p.toml", "--out", "out"])))
    add(Case("input", "batch a FIFO without a writer",
             fifo_input("in.csv", ["solve", "--batch", "in.csv", "--out", "o.csv"])))
    add(Case("input", "run a 2 GB sparse study file",
             sparse("p.toml", 2 * 10**9, ["run", "p.toml", "--out", "out"], TINY.encode())))
    add(Case("input", "batch a 2 GB sparse CSV",
             sparse("in.csv", 2 * 10**9, ["solve", "--batch", "in.csv", "--out", "o.csv"],
                    b"gamma\n2\n")))
    add(Case("input", "NUL byte in a study comment", study(a="[pce]=>#\x00\n[pce]")))
    add(Case("input", "NUL byte in the study title",
             study(a='name = "p"=>name = "p"\ntitle = "a\x00b"')))
    add(Case("input", "NUL byte in a CSV cell", csv_case("gamma,x_note\n2,a\x00b\n")))
    # 3. batch CSV strictness
    for label, text in {"column Eta": "gamma,Eta\n2,0.001\n",
                        "column mu0": "gamma,mu0\n2,0.3\n",
                        "column id (no user prefix)": "gamma,id\n2,7\n"}.items():
        add(Case("csv", label, csv_case(text)))
    add(Case("csv", "valid: depth column", csv_case("gamma,depth\n4,0.1\n4,1.0\n"), ("o.csv",),
             ))
    add(Case("csv", "valid: semicolon-separated", csv_case("gamma;rpm\n4;120\n8;60\n"),
             ("o.csv",)))
    add(Case("csv", "valid: user columns and an invalid row",
             csv_case("gamma,x_id,rho\n4,a,1500\n4,b,-1\n"), ("o.csv",)))
    # 6. numbers: subnormals and values that overflow later
    for args in (["--rho", "1e-320"], ["--rpm", "1e-320"], ["--gravity", "1e-320"],
                 ["--depth", "1e-320"], ["--mu-0", "1e-320"], ["--eta", "1e-320"],
                 ["--I-0", "1e-320"], ["--n-band", "1e-320"], ["--pitch", "1e-320"],
                 ["--r-i", "1e-320"], ["--max-seconds", "1e-320"], ["--rho", "1e308"],
                 ["--max-seconds", "1e300"]):
        add(Case("numbers", "solve --gamma 4 " + " ".join(args),
                 solve_args("--gamma", "4", *args)))
    add(Case("numbers", "NUMBA_NUM_THREADS=0", solve_args("--gamma", "4"),
             env={"NUMBA_NUM_THREADS": "0"}))
    add(Case("numbers", "batch rho 1e-320 and rpm 1e-320",
             csv_case("gamma,rho,rpm\n4,1e-320,120\n4,1500,1e-320\n"), ("o.csv",)))
    for label, rep in {
        "[transients] speeds 1e-320": None,
        "[sobol] target_half_width 1e-320":
            "replicates = 10=>replicates = 10\nmax_replicates = 20\ntarget_half_width = 1e-320",
        "[sobol] conf_level 1e-320": "replicates = 10=>replicates = 10\nconf_level = 1e-320",
        "[noise] sigma 1e-320": "[pce]=>[noise]\nsigma = 1e-320\n[pce]",
        "[soil] rho 1e-320": "[model]\nsoil = \"I\"=>[soil]\nbase = \"I\"\nrho = 1e-320\n[model]",
        "[drill] pitch 1e-320": "[model]=>[drill]\npitch = 1e-320\n[model]",
        "[priors.eta] log_uniform from 1e-320":
            "[pce]=>[priors.eta]\ndist = \"log_uniform\"\nlower = 1e-320\nupper = 1e-3\n[pce]",
        "[priors.eta] log_uniform 1e-15..1e-3":
            "[pce]=>[priors.eta]\ndist = \"log_uniform\"\nlower = 1e-15\nupper = 1e-3\n[pce]",
    }.items():
        if rep is None:
            setup = study("[study]\nname = \"p\"\nkind = \"transients\"\n[transients]\n"
                          "speeds_mm_per_min = [1e-320]\n")
        else:
            setup = study(a=rep)
        add(Case("numbers", label, setup))
    # 7. memory of every kind, strict JSON, names in bytes
    limit = {"AUGER_UQ_MEMORY_LIMIT": "600M"}

    def calibration(extra: str) -> SETUP:
        def setup(d: Path) -> list[str]:
            (d / "m.csv").write_text("gamma,zeta\n2,0.3\n4,0.5\n8,0.6\n")
            (d / "p.toml").write_text(CALIBRATION + extra)
            return ["run", "p.toml", "--out", "out", "--no-progress"]
        return setup

    add(Case("memory", "calibration 4096 walkers x 1e7 steps",
             calibration("[mcmc]\nwalkers = 4096\nmax_steps = 10000000\ndraws = 100000\n"
                         "grid_n = 500\n"), env=limit))
    add(Case("memory", "sweep 1000 gammas x 100 rpms",
             study("[study]\nname = \"p\"\nkind = \"sweep\"\n[sweep]\nrpms = ["
                   + ", ".join(f"{r}.0" for r in range(1, 101)) + "]\n[gamma]\nmin = 1.5\n"
                   "max = 900.0\nn = 1000\n"), env={"AUGER_UQ_MEMORY_LIMIT": "500M"}))
    add(Case("memory", "transients 1000 speeds",
             study("[study]\nname = \"p\"\nkind = \"transients\"\n[transients]\n"
                   "speeds_mm_per_min = [" + ", ".join(f"{s}.5" for s in range(1, 1001))
                   + "]\n"), env={"AUGER_UQ_MEMORY_LIMIT": "500M"}))
    add(Case("memory", "tradeoffs under a 300M limit",
             study("[study]\nname = \"p\"\nkind = \"tradeoffs\"\n"),
             env={"AUGER_UQ_MEMORY_LIMIT": "300M"}))
    add(Case("json", "valid sweep (strict JSON)", study(SWEEP), out_set))
    add(Case("study", "name of 100 four-byte letters",
             study(a='name = "p"=>name = "' + "\U0001d49c" * 100 + '"')))
    add(Case("study", "name of 60 four-byte letters (240 bytes)",
             study(a='name = "p"=>name = "' + "\U0001d49c" * 60 + '"')))
    for case in c:  # what must be refused: an exit 0 there is a silently wrong answer
        case.refuse = (case.family in ("input", "memory", "study")
                       or (case.family in ("numbers", "csv") and not case.outputs))
    return c


@dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str


def execute(case: Case, d: Path, argv: list[str], env: dict[str, str]) -> Outcome | None:
    """Run the command with the case's stdout; None on a hang (killed after TIMEOUT)."""
    cmd = [sys.executable, "-m", "auger_uq.cli", *argv]
    kw: dict = {"cwd": d, "env": env, "stdin": subprocess.DEVNULL, "stderr": subprocess.PIPE}
    devfull = None
    if case.stdout == "closed":
        kw.update(stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    elif case.stdout == "full":
        devfull = open("/dev/full", "w")  # noqa: SIM115 - closed below
        kw["stdout"] = devfull
    else:
        kw["stdout"] = subprocess.PIPE
    proc = subprocess.Popen(cmd, **kw)
    if case.stdout == "broken":
        proc.stdout.close()  # the reader is gone: writes fail with EPIPE
    try:
        if case.sigterm_on:
            deadline = time.monotonic() + TIMEOUT
            while proc.poll() is None and time.monotonic() < deadline:
                if os.path.lexists(d / case.sigterm_on):
                    time.sleep(0.3)
                    proc.send_signal(15)
                    break
                time.sleep(0.05)
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return None
    finally:
        if devfull is not None:
            devfull.close()
    return Outcome(proc.returncode, (out or b"").decode(errors="replace"),
                   err.decode(errors="replace"))


def strict_json_problem(d: Path) -> str:
    """A ``summary.json`` under ``d`` that strict JSON parsers reject (NaN, Infinity), or ''."""
    import json

    def refuse(token: str) -> None:
        raise ValueError(f"bare {token}")

    for path in sorted(d.rglob("summary.json")):
        try:
            json.loads(path.read_text(), parse_constant=refuse)
        except ValueError as err:
            return f"{path.relative_to(d)}: {err}"
    return ""


def classify(case: Case, root: Path = ROOT) -> tuple[str, str]:
    with tempfile.TemporaryDirectory(prefix="probe.") as tmp:
        d = Path(tmp)
        (d / "sentinel.txt").write_text("must survive")
        mounted = False
        if case.tmpfs:
            if os.geteuid() != 0:
                return "clean", "skipped (tmpfs needs root)"
            (d / "out").mkdir(exist_ok=True)
            subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={case.tmpfs}", "tmpfs",
                            str(d / "out")], check=True)
            mounted = True
        try:
            return _classify(case, d, root)
        finally:
            if mounted:
                subprocess.run(["umount", str(d / "out")], check=False)


def _classify(case: Case, d: Path, root: Path) -> tuple[str, str]:
    if True:
        argv = case.setup(d)
        before = snapshot(d)
        env = {**os.environ, "PYTHONPATH": str(root), **case.env}
        t0 = time.perf_counter()
        r = execute(case, d, argv, env)
        if r is None:
            return "crash", f"no exit within {TIMEOUT:g} s (hang)"
        seconds = time.perf_counter() - t0
        after = snapshot(d)
        changed = [k for k, v in before.items() if after.get(k) != v
                   and not (r.returncode == 0 and k.startswith(case.replaces or ("\0",)))]
        if changed:
            return "lost", f"rc {r.returncode}: changed or removed {changed[:3]}"
        new = [k for k in after if k not in before]
        lines = r.stderr.strip().splitlines()
        if case.stdout != "pipe" or case.sigterm_on:
            return _classify_special(case, r, lines, new)
        if "Traceback" in r.stderr or r.returncode not in (0, 2):
            tail = lines[-1] if lines else ""
            return "crash", f"rc {r.returncode}: {tail[:160]}"
        if r.returncode == 2:
            if len(lines) != 1:
                return "crash", f"rc 2 with {len(lines)} lines on stderr: {r.stderr[:160]!r}"
            left = [k for k in new if not k.split("/")[-1] == ".checkpoints"
                    and "/.checkpoints" not in f"/{k}"]
            if left:
                return "crash", f"rc 2 left {left[:3]}: {lines[0][:120]}"
            return "clean", f"rc 2 ({seconds:.1f} s): {lines[0][:150]}"
        if case.refuse:
            return "crash", f"rc 0 ({seconds:.1f} s): accepted, must be refused (silently wrong)"
        missing = [o for o in case.outputs if not (d / o).is_file()]
        if missing:
            return "crash", f"rc 0 without {missing}"
        survived = [g for g in case.gone if os.path.lexists(d / g)]
        if survived:
            return "lost", f"rc 0: {survived} of the replaced result set survive in the new one"
        problem = strict_json_problem(d)
        if problem:
            return "crash", f"rc 0: not strict JSON: {problem}"
        if case.family == "csv":
            dropped = csv_cells_lost(d / "in.csv", d / argv[argv.index("--out") + 1])
            if dropped:
                return "lost", f"rc 0: the output lost input data: {dropped}"
        return "clean", f"rc 0 ({seconds:.1f} s)"


def _classify_special(case: Case, r: Outcome, lines: list[str], new: list[str]
                      ) -> tuple[str, str]:
    """stdout closed, broken or full, and SIGTERM: the verdicts of the issue.

    A broken pipe is a quiet exit (nothing on stderr) that is not 0; a closed or full
    stdout is one line on stderr and not 0 (the printed result is lost); SIGTERM is
    one line and exit 130 or 143 with nothing new but checkpoints.
    """
    if "Traceback" in r.stderr or r.returncode < 0:
        return "crash", f"rc {r.returncode}: {(lines[-1] if lines else '')[:160]}"
    if r.returncode == 0:
        return "lost", f"rc 0 with stdout {case.stdout}: the printed result is lost"
    if case.sigterm_on:
        left = [k for k in new if "/.checkpoints" not in f"/{k}"  # and what holds them
                and not any(o.startswith(f"{k}/.checkpoints") for o in new)]
        if r.returncode not in (130, 143) or len(lines) != 1 or left:
            return "crash", f"rc {r.returncode}, {len(lines)} lines, left {left[:3]}"
        return "clean", f"rc {r.returncode}: {lines[0][:150]}"
    if case.stdout == "broken":
        if lines:
            return "crash", f"rc {r.returncode}, a broken pipe is not quiet: {lines[0][:150]}"
        return "clean", f"rc {r.returncode}, quiet"
    if len(lines) != 1:
        return "crash", f"rc {r.returncode} with {len(lines)} lines on stderr"
    return "clean", f"rc {r.returncode}: {lines[0][:150]}"


def csv_cells_lost(src: Path, dst: Path) -> str:
    """What of ``src`` is not in ``dst`` (a column, a cell, an overwritten value), or ''."""
    import csv

    def rows(path: Path) -> list[list[str]]:
        with path.open(newline="", encoding="utf-8-sig", errors="replace") as fh:
            first = fh.readline()
            fh.seek(0)
            delimiter = ";" if ";" in first and "," not in first else ","
            return [r for r in csv.reader(fh, delimiter=delimiter)
                    if r and any(c.strip() for c in r)]

    if not dst.is_file():
        return f"no output file {dst.name}"
    a, b = rows(src), rows(dst)
    head_a, head_b = [c.strip() for c in a[0]], b[0]
    if head_b[:len(head_a)] != head_a:
        return f"header {head_a} became {head_b}"
    if len(a) != len(b):
        return f"{len(a) - 1} rows became {len(b) - 1}"
    for i, (ra, rb) in enumerate(zip(a[1:], b[1:], strict=True), start=2):
        if any(c.strip() for c in ra[len(head_a):]):
            return f"row {i} has values beyond the header: {ra[len(head_a):]}"
        if [c.strip() for c in ra[:len(head_a)]] != [c.strip() for c in rb[:len(head_a)]] + [
                ""] * (len(head_a) - len(rb)):
            return f"row {i}: {ra} became {rb}"
    if len(set(head_a)) != len(head_a):
        return f"duplicate names in {head_a}: one column is lost in a dict per row"
    return ""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="run the cases whose family or name contains this")
    parser.add_argument("-v", "--verbose", action="store_true", help="print every case")
    parser.add_argument("--round", choices=("all", "1", "2"), default="all",
                        help="the cases of issue 13 (1), of issue 22 (2), or both")
    parser.add_argument("--root", type=Path, default=ROOT,
                        help="source tree of the auger_uq to probe (default: this one)")
    args = parser.parse_args(argv)
    counts = {"tried": 0, "clean": 0, "crash": 0, "lost": 0}
    t0 = time.perf_counter()
    with servers() as ports:
        for case in (cases(ports) if args.round in ("all", "1") else []) + (
                cases_round2() if args.round in ("all", "2") else []):
            if args.only and args.only not in f"{case.family} {case.name}":
                continue
            verdict, detail = classify(case, args.root)
            counts["tried"] += 1
            counts[verdict] += 1
            if verdict != "clean" or args.verbose:
                print(f"{verdict:5s} [{case.family}] {case.name}: {detail}", flush=True)
    print(f"tried {counts['tried']} / clean {counts['clean']} / crash {counts['crash']} / "
          f"lost {counts['lost']} ({time.perf_counter() - t0:.0f} s)")
    return 0 if counts["crash"] == counts["lost"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
