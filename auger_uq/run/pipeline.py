"""Run a study file end to end: datasets, figures, report.

``run_study(config, out_dir)`` writes ``out_dir/NAME.nc``, the figures
``out_dir/NAME/*.png``, ``out_dir/NAME/report.md`` and
``out_dir/NAME/summary.json`` (the numbers ``results/README.md`` is built
from). Every file is written atomically, so a killed run never leaves a
truncated result and never replaces a good one with a broken one.
"""

from __future__ import annotations

import builtins
import json
import math
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from auger_uq._base.atomic import OutputError, check_target, probe_directory, write_text_atomic
from auger_uq._base.interrupt import BoundedCalls, deferred_interrupt
from auger_uq.outputs.files import as_read_back, summary_json
from auger_uq.outputs.html import GENERATOR as HTML_GENERATOR
from auger_uq.outputs.html import write_index_html, write_report_html
from auger_uq.outputs.report import write_results_readme
from auger_uq.run import publish  # publish.publish_set: the tests interrupt it there
from auger_uq.run.budget import check_memory
from auger_uq.run.checkpoint import ChunkCheckpoint
from auger_uq.spec import kinds as registry
from auger_uq.spec.study_file import StudyConfig, StudyError, check_scheduler_address
from auger_uq.uq.evaluation import MapLike


def _progress_map(inner: MapLike, desc: str, enabled: bool | None):
    """Wrap a map-like callable with a tqdm bar over chunks on a terminal; elsewhere (a log,
    a pipe) one line per stage on stderr, unless ``enabled`` is False."""

    def mapped(func, chunks):
        from tqdm.auto import tqdm

        chunks = list(chunks)
        disable = (not enabled) if enabled is not None else None
        if enabled is None and not sys.stderr.isatty():
            print(f"{desc}: evaluating {len(chunks)} chunks", file=sys.stderr, flush=True)
        bar = tqdm(total=len(chunks), desc=desc, unit="chunk", disable=disable, leave=False)
        try:
            for result in inner(func, chunks):
                bar.update(1)
                yield result
        finally:
            bar.close()

    return mapped


SCHEDULER_VALID = "a dask.distributed scheduler address such as tcp://10.0.0.5:8786"

SCHEDULER_TIMEOUT_ENV = "AUGER_UQ_SCHEDULER_TIMEOUT"
"""Environment variable: seconds to wait for a scheduler's handshake (default 10)."""


def _scheduler_timeout() -> float:
    text = os.environ.get(SCHEDULER_TIMEOUT_ENV, "10")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= 3600):
        raise StudyError(f"{SCHEDULER_TIMEOUT_ENV}: must be a number of seconds in (0, 3600], "
                         f"got {text!r}")
    return value


def probe_scheduler(host: str, port: int, timeout: float, where: str, address: str) -> None:
    """Check that a dask.distributed scheduler answers at ``host:port`` within ``timeout`` s.

    A dask TCP listener writes its handshake as soon as a connection is accepted:
    an 8-byte length, then that many bytes of frames (a few hundred bytes). Its
    absence (an HTTP server waits for a request) or a length that is no handshake's
    (a server sending something else; distributed itself would try to allocate it,
    e.g. 3 EiB) is refused here, before distributed's Client sees the connection.

    Raises
    ------
    StudyError
        One line: name not resolved, connection refused, no handshake, not a scheduler.
    """
    import struct
    from concurrent.futures import ThreadPoolExecutor
    from concurrent.futures import TimeoutError as FutureTimeout

    pool = ThreadPoolExecutor(max_workers=1)
    try:
        infos = pool.submit(socket.getaddrinfo, host, port, type=socket.SOCK_STREAM).result(
            timeout)
    except FutureTimeout:
        raise StudyError(f"{where}: cannot resolve the host of {address!r} within "
                         f"{timeout:g} s") from None
    except OSError as err:
        raise StudyError(f"{where}: cannot resolve the host of {address!r}: "
                         f"{err.strerror or err}") from None
    finally:
        pool.shutdown(wait=False)
    family, kind, proto, _, sockaddr = infos[0]
    deadline = time.monotonic() + timeout
    try:
        with socket.socket(family, kind, proto) as sock:
            sock.settimeout(timeout)
            sock.connect(sockaddr)

            def read(n: int) -> bytes:
                data = b""
                while len(data) < n:
                    sock.settimeout(max(1e-3, deadline - time.monotonic()))
                    part = sock.recv(n - len(data))
                    if not part:
                        raise ConnectionResetError("connection closed")
                    data += part
                return data

            (size,) = struct.unpack("<Q", read(8))
            if not 16 <= size <= 2**20:
                raise ValueError(f"a first message of {size} bytes")
            payload = read(size)
            (n_frames,) = struct.unpack_from("<Q", payload)
            if not 1 <= n_frames <= 64 or 8 * (n_frames + 1) > size:
                raise ValueError(f"{n_frames} frames in the first message")
    except TimeoutError:
        raise StudyError(f"{where}: {address!r} is not a dask.distributed scheduler: no "
                         f"handshake within {timeout:g} s (valid: {SCHEDULER_VALID})") from None
    except ValueError as err:
        raise StudyError(f"{where}: {address!r} is not a dask.distributed scheduler: {err} "
                         f"(valid: {SCHEDULER_VALID})") from None
    except OSError as err:
        raise StudyError(f"{where}: cannot connect to {address!r}: "
                         f"{err.strerror or type(err).__name__}") from None


def connect_dask(address: str, where: str = "--scheduler"):
    """A :class:`distributed.Client` of the scheduler at ``address``; bad input otherwise.

    The workers must run the same auger_uq, numpy and numba as this process, or the
    dataset could differ from an in-process run; a mismatch is refused.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``tcp://10.0.0.5:8786`` (checked by
        :func:`auger_uq.spec.study_file.check_scheduler_address`).
    where : str
        Names the setting in error messages (the option, or ``FILE: [run] scheduler``).

    Raises
    ------
    InputError
        One line: malformed address, scheduler not answering its handshake within
        ``AUGER_UQ_SCHEDULER_TIMEOUT`` seconds (:func:`probe_scheduler`, 10 by
        default), workers that cannot import auger_uq or run other versions of it,
        numpy or numba.
    """
    from distributed import Client  # optional, and slow to import: only for a scheduler

    scheme, host, port = check_scheduler_address(address, where)
    timeout = _scheduler_timeout()
    if scheme == "tcp":
        probe_scheduler(host, port, timeout, where, address)
    try:
        client = Client(f"{scheme}://{address.split('://', 1)[-1]}", set_as_default=False,
                        timeout=timeout)
    except ValueError as err:
        raise StudyError(f"{where}: {str(err).splitlines()[0]} (valid: {SCHEDULER_VALID}), "
                         f"got {address!r}") from None
    except (OSError, TimeoutError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise StudyError(f"{where}: cannot connect to {address!r}: {first}") from None
    mine = _versions()
    try:
        theirs = client.run(_versions)
    except Exception as err:  # noqa: BLE001 - e.g. auger_uq missing on a worker
        client.close()
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise StudyError(f"{where}: the workers of {address!r} cannot run auger_uq "
                         f"({type(err).__name__}: {first}); install it on every worker") from None
    for worker, versions in sorted(theirs.items()):
        if versions != mine:
            client.close()
            diff = ", ".join(f"{k} {versions.get(k)} (here {v})" for k, v in mine.items()
                             if versions.get(k) != v)
            raise StudyError(f"{where}: worker {worker} of {address!r} runs {diff}; install "
                             "the same versions on every worker")
    return client


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    return {p: version(p) for p in ("auger_uq", "numpy", "numba")}


def dask_map(client, window: int | None = None) -> MapLike:
    """``map(func, chunks)`` on a Dask cluster, streaming, results in order.

    At most ``window`` chunks are in flight (default: four per worker thread of
    the cluster now, at least 16). The oldest one and every done one after it are
    fetched in one ``gather`` and handed on, and as many new chunks are submitted:
    neither the client nor the cluster holds the whole design, results are
    released once consumed, and there are few round trips per chunk (3-5 ms a
    task on a loaded 2-core LocalCluster, against 8 ms fetching results one by
    one and 2.5-4.5 ms for ``client.map`` of everything at once). A generator left
    early (an error, Ctrl-C) cancels what it had submitted.
    """

    def mapped(func, chunks):
        from collections import deque
        from itertools import islice

        size = window or max(16, 4 * sum(client.nthreads().values()))
        source = iter(chunks)
        pending: deque = deque()

        def top_up() -> None:
            more = list(islice(source, size - len(pending)))
            if more:
                pending.extend(client.map(func, more, pure=False))

        top_up()
        try:
            while pending:
                done = [pending.popleft()]  # gather waits for it ...
                while pending and pending[0].done():  # ... and takes the done ones after it
                    done.append(pending.popleft())
                results = client.gather(done)
                top_up()
                yield from results
        finally:
            for fut in pending:
                fut.cancel()

    return mapped


def _exit_with_parent(parent: int, interval: float = 0.5) -> None:
    """Worker initializer: end this worker when its parent has gone (e.g. ``kill -9``).

    A killed run would otherwise leave its pool's workers waiting forever for work.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def make_map(config: StudyConfig, workers: int | None = None, scheduler: str | None = None):
    """The map-like callable of the run: in-process, local processes, or a Dask cluster.

    Parameters
    ----------
    config : StudyConfig
        Its ``[run]`` workers and scheduler are the defaults.
    workers : int, optional
        Local worker processes (0 or 1: in-process).
    scheduler : str, optional
        Address of a running dask.distributed scheduler; wins over ``workers``.

    Returns
    -------
    map, closer
        ``closer()`` shuts the pool or client down.
    """
    if scheduler is None and config.scheduler:
        scheduler, where = config.scheduler, f"{config.path}: [run] scheduler"
    else:
        where = "--scheduler"
    workers = config.workers if workers is None else workers
    if scheduler:
        client = connect_dask(scheduler, where)
        return dask_map(client), client.close
    if workers and workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: numba's OpenMP threads refuse to run in a child forked from a
        # process that has used them (the nominal lines, an earlier study of the run).
        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_exit_with_parent, initargs=(os.getpid(),))
        return pool.map, (lambda: pool.shutdown(wait=True, cancel_futures=True))
    return builtins.map, (lambda: None)


def checkpoint_dir(config: StudyConfig, out_dir: str | Path) -> Path:
    """Where the chunk checkpoints of a run go: ``out_dir/.checkpoints/NAME``."""
    return Path(out_dir) / ".checkpoints" / config.name


RESULTS_README_MARK = "Generated by `auger-uq run`"
"""Text every ``DIR/README.md`` written by :func:`auger_uq.outputs.report.write_results_readme` has
in its first lines; a ``README.md`` without it is not auger_uq's and is never replaced."""


def check_outputs(config: StudyConfig, out_dir: str | Path, where: str = "--out") -> None:
    """Refuse, before any work, an output directory whose files a run would damage or fail on.

    Every target must be new or of the kind a run replaces (``NAME.nc``,
    ``NAME/report.md``, ``NAME/summary.json`` regular files; ``DIR``, ``NAME/``,
    ``.checkpoints/NAME/`` directories); ``DIR/README.md`` must be one written by
    auger_uq (:data:`RESULTS_README_MARK`); every other study's ``summary.json`` in
    ``DIR`` must be readable (``DIR/README.md`` is rebuilt from all of them); and
    files must be creatable in ``DIR``. Nothing is created.

    Raises
    ------
    OutputError
        One line naming ``--out`` and the path.
    """
    if not str(out_dir).strip():
        raise OutputError(f"{where}: must be a directory path, got {str(out_dir)!r}")
    out_dir = Path(out_dir)
    name = config.name
    check_target(out_dir, where, directory=True)
    check_target(out_dir / name, where, directory=True)
    check_target(out_dir / ".checkpoints", where, directory=True)
    check_target(checkpoint_dir(config, out_dir), where, directory=True)
    for path in (out_dir / f"{name}.nc", out_dir / name / "report.md",
                 out_dir / name / "report.html", out_dir / name / "summary.json",
                 out_dir / "README.md", out_dir / "index.html"):
        check_target(path, where)
    index = out_dir / "index.html"
    if index.is_file():
        try:
            ours = HTML_GENERATOR in index.read_text(errors="replace")[:2000]
        except OSError as err:
            raise OutputError(f"{where}: cannot read {index}: {err.strerror or err}") from None
        if not ours:
            raise OutputError(f"{where}: {index} was not written by auger-uq run and would be "
                              "replaced (valid: a directory without an index.html, or an "
                              "auger_uq results directory)")
    readme = out_dir / "README.md"
    if readme.is_file():
        try:
            head = readme.read_text(errors="replace")[:2000]
        except OSError as err:
            raise OutputError(f"{where}: cannot read {readme}: {err.strerror or err}") from None
        if RESULTS_README_MARK not in head:
            raise OutputError(f"{where}: {readme} was not written by auger-uq run and would be "
                              "replaced (valid: a directory without a README.md, or an "
                              "auger_uq results directory)")
    if out_dir.is_dir():
        for summary in sorted(out_dir.glob("*/summary.json")):
            if summary.parent.name == name:
                continue  # replaced by this run
            try:
                ok = isinstance(json.loads(summary.read_text()), dict)
            except (OSError, UnicodeDecodeError, ValueError):
                ok = False
            if not ok:
                raise OutputError(f"{where}: {summary} is not a readable summary (DIR/README.md "
                                  "is rebuilt from every */summary.json; valid: rerun that "
                                  "study or remove the file)")
    probe_directory(out_dir, where)


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C while a study's outputs were being written: they were all written first.

    Attributes
    ----------
    summary : dict
        The study's summary, as :func:`run_study` returns it.
    """

    def __init__(self, summary: dict[str, Any]) -> None:
        super().__init__()
        self.summary = summary


def produce(config: StudyConfig, out_dir: Path, mapper: MapLike) -> dict[str, Any]:
    """Compute a study with its kind (:mod:`auger_uq.spec.kinds`), save, draw, summarise.

    The one epilogue of every kind: ``compute(spec, map)``; ``save`` to ``out_dir/NAME.nc``;
    ``figures`` and ``files`` under ``out_dir/NAME/``; ``summarize`` (the figures recorded in
    it); ``report.md`` from ``render`` of its ``view``; ``notify`` (warnings). Returns the
    summary.
    """
    kind = registry.get(config.kind)
    result = kind.compute(config, mapper)
    kind.save(result, out_dir / f"{config.name}.nc")
    figures = kind.figures(result, out_dir / config.name)
    kind.files(result, out_dir / config.name)
    summary = kind.summarize(result)
    summary["figures"] = [str(p.relative_to(out_dir)) for p in figures]
    write_text_atomic(out_dir / config.name / "report.md",
                      kind.render(kind.view(result), as_read_back(summary)))
    kind.notify(config, summary)
    return summary


def run_study(
    config: StudyConfig,
    out_dir: str | Path = "runs",
    *,
    progress: bool | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
) -> dict[str, Any]:
    """Run one study and write its outputs.

    Parameters
    ----------
    config : StudyConfig
        A validated study (:func:`auger_uq.spec.study_file.load_study`).
    out_dir : path
        Output directory (created); results go to ``out_dir/NAME.nc`` and
        ``out_dir/NAME/``.
    progress : bool or None
        Progress bar: None shows it only on a terminal.
    workers, scheduler : optional
        Override the study's ``[run]`` backend.
    resume : bool
        Reuse the chunks checkpointed under ``out_dir/.checkpoints/NAME/`` by an
        interrupted run (see :mod:`auger_uq.run.checkpoint`); False evaluates every
        chunk. The checkpoints are removed once every output is written.

    Returns
    -------
    dict
        The summary written to ``summary.json``; ``chunks_evaluated`` and
        ``chunks_from_checkpoint`` count the model calls made and skipped;
        ``memory_estimate_gb`` is the estimated peak (:mod:`auger_uq.run.budget`).

    Raises
    ------
    InputError
        Bad study (:func:`check_study`), an output directory a run would damage
        (:func:`check_outputs`), more memory than available
        (:func:`auger_uq.run.budget.check_memory`), a checkpoint directory of another
        chunk size with ``resume``, an unreachable scheduler: nothing is written then.
        An output that cannot be written after the work (no space left, ...):
        nothing of the study is written, its checkpoints are kept for ``resume``.
    KeyboardInterrupt
        Ctrl-C during the work: nothing of the study is written, the checkpoints
        are kept. :class:`StudyInterrupted` if it came while the outputs were being
        written: they were completed first.

    Notes
    -----
    The study writes into a staging directory ``out_dir/.NAME.PID.*.staging`` that is
    published only once every file is written, as one set
    (:func:`auger_uq.run.publish.publish_set`: ``NAME/`` swapped by one rename,
    ``NAME.nc`` after it, the summary recording the dataset's SHA-256), so a failure or
    an interruption never leaves a partial or mixed result set, and nothing of a
    replaced set survives. What a killed run left is finished or removed by the next
    run of the study (:func:`auger_uq.run.publish.recover_publications`).
    """
    import shutil

    check_study(config)
    out_dir = Path(out_dir)
    publish.recover_publications(out_dir, config.name)  # what a killed run left, first
    check_outputs(config, out_dir)
    estimate = check_memory(config, None if scheduler else workers)
    checkpoint = ChunkCheckpoint(checkpoint_dir(config, out_dir), resume=resume,
                                 chunk_size=config.chunk_size)
    t0 = time.perf_counter()
    mapper, close = make_map(config, workers, scheduler)
    checkpoint.inner = lambda func, chunks: mapper(BoundedCalls(func), chunks)
    created = [p for p in (out_dir, *out_dir.parents) if not p.exists()]
    staging: Path | None = None
    try:
        try:
            try:
                out_dir.mkdir(parents=True, exist_ok=True)
                staging = Path(tempfile.mkdtemp(prefix=f".{config.name}.{os.getpid()}.",
                                                suffix=".staging", dir=out_dir))
            except OSError as err:
                raise OutputError(f"--out: cannot write to {out_dir}: "
                                  f"{err.strerror or err}") from None
            summary = produce(config, staging, _progress_map(checkpoint, config.name,
                                                             progress))
        finally:
            close()
        summary["run_seconds"] = round(time.perf_counter() - t0, 1)
        summary["study"] = config.name
        summary["kind"] = config.kind
        summary.update(estimate.summary())
        if checkpoint.evaluated or checkpoint.reused:
            summary["chunks_evaluated"] = checkpoint.evaluated
            summary["chunks_from_checkpoint"] = checkpoint.reused
        try:
            summary["dataset_sha256"] = publish.sha256_file(staging / f"{config.name}.nc")
        except OSError as err:
            raise OutputError(f"cannot read {staging / config.name}.nc: "
                              f"{err.strerror or err}") from None
        write_text_atomic(staging / config.name / "summary.json",
                          summary_json(summary))
        write_report_html(staging / config.name)  # every kind's report.md, as one page
        with deferred_interrupt(raise_at_exit=False) as interrupts:
            check_outputs(config, out_dir)  # still safe after the work
            publish.publish_set(staging, out_dir, config.name)
            write_results_readme(out_dir)
            write_index_html(out_dir)
            checkpoint.remove()
        if interrupts.pending:
            raise StudyInterrupted(summary)
    except OutputError as err:  # name the final path, not the staging one
        message = str(err) if staging is None else str(err).replace(str(staging), str(out_dir))
        raise OutputError(message) from None
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        for d in created:  # directories this run created, if it left them empty
            try:
                d.rmdir()
            except OSError:
                break
    return summary


def check_study(config: StudyConfig) -> None:
    """Checks of a study that need the model, before anything runs: its kind's ``check``
    (:mod:`auger_uq.spec.kinds`; by default :func:`auger_uq.studies.checks.check_priors`).

    Raises
    ------
    StudyError
        ``FILE: [table] ...`` naming the key and the valid range.
    """
    registry.get(config.kind).check(config)
