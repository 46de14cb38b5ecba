"""Many clips at once, a run that survives anything: a folder tree or a list of files, on
supervised local processes or a Dask cluster, streamed to disk, resumable.

Each clip is one task: read, extract, measure, write its ``.keys.json``. Whatever happens to
a clip (a ``FormatError``, any other exception, its worker killed by a signal or exiting,
its time limit) becomes a record with the file, the error and the exit kind, and the rest go
on; the summary is always written. Every clip's outcome is appended to ``records.jsonl``
when it finishes, and the dataset summary is built from a bounded structure
(:mod:`keyposes.batch.summary`), so memory does not grow with the records. Records are typed
(:mod:`keyposes.batch.records`: :class:`ClipRecord`, :class:`Failure`, :class:`Skipped`).

The output folder
-----------------
``manifest.json``
    What the run is (``Settings.to_dict``, reading options, keyposes version, and their
    SHA-256), its status (``running``, ``complete``, ``interrupted``) and counts. A run with
    other settings into the same folder is refused (``SettingsError``) unless asked to
    replace it: records of two settings are never mixed. It can be given back as
    ``keyposes batch --config manifest.json`` to repeat the run exactly.
``<sub-folders>/<stem>.keys.json``
    One record per clip done (:meth:`keyposes.result.Result.to_json` plus ``input_sha256``,
    the SHA-256 of the clip's file(s): an ``.amc`` with its ``.asf``).
``records.jsonl``, ``summary.json``, ``summary.csv``
    Every clip's outcome of this run (done, resumed, failed, skipped), the dataset figures
    and the failures and skips, one row per clip done.

Executors
---------
``jobs=N`` (default 1)
    ``N`` supervised worker processes (:class:`keyposes.batch.pool.SupervisedPool`); even one
    worker keeps a crash in native code out of the parent.
``in_process=True``
    In this process, one clip after another (no isolation: for library use and debugging).
``scheduler="local"`` or ``"tcp://host:8786"``
    Dask (:class:`keyposes.batch._dask.DaskRunner`). Needs ``pip install keyposes[dask]``.

Each task's t-SNE runs on one thread unless the settings say otherwise, so the same settings
give the same keys whatever the executor.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from keyposes.batch import _faults
from keyposes.batch.files import (
    MANIFEST,
    MOTION_SUFFIXES,
    Found,
    clean_temporary_files,
    find_inputs,
    input_files,
    input_sha256,
    linked_folder,
    output_paths,
    previous_outputs,
    read_manifest,
    settings_hash,
)
from keyposes.batch.pool import SupervisedPool, failure
from keyposes.batch.records import ClipRecord, Failure, Record, Skipped
from keyposes.batch.summary import LEDGER, Ledger, SummaryBuilder, write_csv_from_ledger
from keyposes.embedding import BUILT_IN, Embedding, embedding
from keyposes.embedding import using as using_embeddings
from keyposes.errors import FormatError, SettingsError
from keyposes.io import read
from keyposes.io._atomic import atomic_write_text
from keyposes.pipeline import extract
from keyposes.result import BATCH_COLUMNS
from keyposes.selection import Selector, selector, using
from keyposes.settings import Settings
from keyposes.versions import version

__all__ = [
    "MOTION_SUFFIXES",
    "BatchRun",
    "ClipRecord",
    "Failure",
    "Found",
    "Record",
    "Skipped",
    "find_inputs",
    "find_motion_files",
    "one_thread_per_clip",
    "run_batch",
    "run_clip",
    "run_identity",
]

_KINDS: tuple[tuple[type[BaseException], str], ...] = (
    (FormatError, "format-error"),
    (SettingsError, "settings-error"),
    (OSError, "os-error"),
)


def find_motion_files(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """The clips of :func:`~keyposes.batch.files.find_inputs` (without the skipped paths)."""
    return list(find_inputs(paths).files)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, (FormatError, SettingsError)) else f"{type(exc).__name__}: {text}"


def run_clip(
    path: str,
    out: str | None,
    settings: Settings,
    reading: Mapping[str, Any],
    entry: Selector | None = None,
    embedder: Embedding | None = None,
) -> ClipRecord | Failure:
    """One task: read ``path``, extract, write the record to ``out``; never raises an
    ``Exception`` (a failure is returned as a record).

    ``entry`` and ``embedder`` are the registry entries of ``settings.method`` and
    ``settings.embedding`` as the caller has them: a selector or an embedding registered at run
    time in the parent (a plugin) answers for its name in this task (:func:`keyposes.selection.using`,
    :func:`keyposes.embedding.using`; the worker's registries are left as they are), so that it runs
    there too (its functions must be importable by the worker, as pickling requires).

    Returns
    -------
    ClipRecord or Failure
        ``row`` is :data:`~keyposes.result.BATCH_COLUMNS`.
    """
    t0 = time.perf_counter()
    with (
        using({} if entry is None else {settings.method: entry}),
        using_embeddings({} if embedder is None else {settings.embedding: embedder}),
    ):
        return _run_clip(path, out, settings, reading, t0)


def _run_clip(
    path: str, out: str | None, settings: Settings, reading: Mapping[str, Any], t0: float
) -> ClipRecord | Failure:
    from keyposes.outputs import dumps  # JSON that refuses NaN

    try:
        _faults.inject(path)
        files = input_files(Path(path), reading)
        sha = input_sha256(files)
        with warnings.catch_warnings():
            # a truncated file read on request: its warning is the caller's to show, not ours
            warnings.simplefilter("ignore")
            motion = read(path, **dict(reading))
        result = extract(motion, settings).result
        record = {**result.to_json(), "input_sha256": sha, "inputs": [str(f) for f in files]}
        text = dumps(record) + "\n"
        if out is not None:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(out, text, protect=files)
    except (Exception, SystemExit) as exc:
        kind = next((k for t, k in _KINDS if isinstance(exc, t)), "exception")
        return failure(path, kind, _one_line(exc), time.perf_counter() - t0)
    row = result.row()
    return ClipRecord(
        path,
        "ok",
        out,
        sha,
        tuple(int(k) for k in result.keys),
        {k: row[k] for k in BATCH_COLUMNS},
        seconds=round(time.perf_counter() - t0, 4),
    )


def run_identity(settings: Settings, reading: Mapping[str, Any]) -> dict[str, Any]:
    """What makes two runs the same: settings, reading options and keyposes version."""
    return {
        "keyposes": version(),
        "settings": settings.to_dict(),
        "reading": {
            k: (None if v is None else str(v) if k in ("asf", "body_model") else v) for k, v in sorted(reading.items())
        },
    }


def _resumed(path: Path, out: Path, settings: Settings, reading: Mapping[str, Any]) -> ClipRecord | None:
    """The record of a clip whose output is complete for this input and these settings."""
    try:
        rec = json.loads(out.read_text())
        if rec.get("settings") != settings.to_dict():
            return None
        sha = input_sha256(input_files(path, reading))
        if rec.get("input_sha256") != sha:
            return None
        from keyposes.result import Result

        row = Result.from_json(rec).row()
    except (OSError, ValueError, KeyError, TypeError):
        return None  # missing, cut, changed or foreign: run it again
    return ClipRecord(
        str(path),
        "resumed",
        str(out),
        sha,
        tuple(rec["keys"]),
        {k: row[k] for k in BATCH_COLUMNS},
        reason="resumed: its record is complete, for this input (SHA-256) and these settings",
    )


@dataclass(frozen=True)
class BatchRun:
    """What a run did: its summary (``summary.json``), folder and the files it wrote."""

    summary: dict[str, Any]
    out_dir: Path
    interrupted: bool
    written: tuple[Path, ...]


def _prepare(out_dir: Path, identity: dict[str, Any], digest: str, overwrite: bool) -> list[Path]:
    """Refuse a folder holding another run (unless ``overwrite``); clean leftovers."""
    out_dir.mkdir(parents=True, exist_ok=True)
    old = read_manifest(out_dir) if not overwrite else None
    if old is not None and old["settings_sha256"] != digest:
        theirs, ours = old.get("settings", {}), identity["settings"]
        diff = [k for k in sorted(set(theirs) | set(ours)) if theirs.get(k) != ours.get(k)]
        if old.get("reading") != identity["reading"]:
            diff.append("reading options")
        if old.get("keyposes") != identity["keyposes"]:
            diff.append("keyposes version")
        raise SettingsError(
            f"{out_dir} holds a run with other settings ({', '.join(diff) or 'settings'} differ); "
            "give another --out, or --overwrite to replace it"
        )
    earlier = previous_outputs(out_dir)
    if old is None and earlier and not overwrite:
        raise SettingsError(
            f"{out_dir} holds keyposes outputs without a manifest ({earlier[0].name}); "
            "give another --out, or --overwrite to replace them"
        )
    if overwrite:
        for p in earlier:
            p.unlink()
    return clean_temporary_files(out_dir)


class _Stops:
    """While a run lasts, the stop signals (Ctrl-C's ``SIGINT``, and those the caller adds)
    raise ``KeyboardInterrupt``, but never inside :meth:`critical` (a ledger line and its
    count), where the stop waits for the end of it; once :meth:`hold` is called (the run is
    writing its summary) they are ignored. Only the main thread can own signals: elsewhere
    this does nothing and ``KeyboardInterrupt`` comes as Python delivers it."""

    def __init__(self, signals: Sequence[int]):
        self.signals, self.depth, self.pending, self.held = tuple(signals), 0, False, False
        self._old: dict[int, Any] = {}

    def _handler(self, signum: int, frame: object) -> None:
        if self.held:
            return
        if self.depth:
            self.pending = True
            return
        raise KeyboardInterrupt

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
        if not self.depth and self.pending and not self.held:
            self.pending = False
            raise KeyboardInterrupt

    def hold(self) -> None:
        self.held = True

    def __enter__(self) -> _Stops:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in self.signals}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


class _InProcess:
    def __init__(self) -> None:
        self.current: int | None = None

    def running(self) -> list[int]:
        return [] if self.current is None else [self.current]

    def results(self, tasks: Sequence[tuple[int, tuple[Any, ...]]]) -> Iterator[tuple[int, Any]]:
        for index, args in tasks:
            self.current = index
            rec = run_clip(*args)
            self.current = None
            yield index, rec

    def close(self) -> None:
        pass


def one_thread_per_clip(settings: Settings) -> Settings:
    """``settings`` with the embedding on one thread (its ``threads_option``, t-SNE's ``n_jobs``)
    unless they choose the threads themselves.

    A batch already runs one clip per worker, so t-SNE's own threads (every core from 2,000
    frames by default) would only oversubscribe the cores; the keys are the same either way
    (the thread count does not change the embedding, docs/method.md)."""
    option = embedding(settings.embedding).threads_option
    if not settings.embeds or option is None or settings.embedding_options.get(option) is not None:
        return settings
    return settings.replace(embedding_options={**settings.embedding_options, option: 1})


def run_batch(
    paths: Sequence[str | os.PathLike[str]] | Found,
    settings: Settings,
    out_dir: str | os.PathLike[str],
    *,
    reading: Mapping[str, Any] | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    in_process: bool = False,
    resume: bool = False,
    overwrite: bool = False,
    timeout: float | None = None,
    on_record: Callable[[Record], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    stop_signals: Sequence[int] = (signal.SIGINT,),
) -> BatchRun:
    """Extract key frames of every clip in ``paths`` into ``out_dir``.

    Parameters
    ----------
    paths : sequence of paths, or Found
        Files and folders (:func:`~keyposes.batch.files.find_inputs`), or its result.
    settings : Settings
    out_dir : path
        The run's folder (see the module's docstring).
    reading : mapping, optional
        Keyword arguments of :func:`keyposes.io.read`: ``length_unit``, ``asf``,
        ``allow_truncated``.
    jobs : int
        Worker processes, or Dask workers of ``scheduler="local"``.
    scheduler : str, optional
        ``"local"`` or a Dask scheduler address.
    in_process : bool
        Run in this process (no isolation from crashes).
    resume : bool
        Skip clips whose records are complete for their input's SHA-256 and these settings.
    overwrite : bool
        Replace a run with other settings (its records and run files are deleted first).
    timeout : float, optional
        Seconds per clip on local workers, after which the worker is killed.
    on_record : callable, optional
        Called with each ledger record as it is written (progress).
    on_start : callable, optional
        Called once with (clips to run, clips resumed or skipped) before the first task.
    stop_signals : sequence of int
        Signals that stop the run the way Ctrl-C does (the CLI adds ``SIGTERM``).

    Returns
    -------
    BatchRun
        ``interrupted`` is true when ``KeyboardInterrupt`` stopped it: the tasks in flight
        are recorded as ``interrupted``, the queued ones as not started, and the summary
        and manifest are written with ``status = "interrupted"``.

    Raises
    ------
    SettingsError
        ``jobs`` below 1, or ``out_dir`` holding a run with other settings.
    """
    if jobs < 1:
        raise SettingsError(f"--jobs must be at least 1, got {jobs}")
    if timeout is not None and not timeout > 0:
        raise SettingsError(f"--timeout must be a positive number of seconds, got {timeout}")
    reading = dict(reading or {})
    settings = one_thread_per_clip(settings)
    inputs = paths if isinstance(paths, Found) else find_inputs(paths)
    out_dir = Path(out_dir)
    identity = run_identity(settings, reading)
    digest = settings_hash(identity)
    cleaned = _prepare(out_dir, identity, digest, overwrite)
    # Record names are decided once: the names an earlier run of this folder gave are kept
    # (and no other clip takes one), so a clip added later cannot move another's record.
    earlier = (read_manifest(out_dir) or {}).get("outputs") if not overwrite else None
    outs = output_paths(list(inputs.files), out_dir, earlier if isinstance(earlier, dict) else None)
    decided = dict(earlier) if isinstance(earlier, dict) else {}
    decided.update(
        (os.path.abspath(p), o.relative_to(out_dir).as_posix()) for p, o in zip(inputs.files, outs, strict=True)
    )
    ledger = Ledger(out_dir / LEDGER)  # before the manifest says "running": a link there is refused first
    started = time.time()
    executor = "dask " + scheduler if scheduler else "in process" if in_process else f"{jobs} worker process(es)"
    manifest: dict[str, Any] = {
        **identity,
        "settings_sha256": digest,
        "status": "running",
        "executor": executor,
        "started": started,
        "inputs": [str(p) for p in inputs.files],
        "outputs": dict(sorted(decided.items())),
    }
    atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    builder = SummaryBuilder()
    interrupted = False
    stops = _Stops(stop_signals)
    with stops, ledger:

        def note(rec: Record) -> None:
            with stops.critical():
                ledger.append(rec)
                builder.add(rec)
                if on_record is not None:
                    on_record(rec)

        tasks = []
        # an embedding registered at run time travels with each task (a worker starts with the built-in ones)
        embedder = embedding(settings.embedding) if settings.embeds else None
        if embedder is not None and BUILT_IN.get(settings.embedding) is embedder:
            embedder = None
        for s in inputs.skipped:
            note(s)
        for i, (p, o) in enumerate(zip(inputs.files, outs, strict=True)):
            link = linked_folder(out_dir, o)
            if link is not None:
                note(
                    failure(
                        str(p),
                        "os-error",
                        f"{link} is a symbolic link to a folder: records are written only "
                        f"inside {out_dir}, never through a link",
                    )
                )
                continue
            done = _resumed(p, o, settings, reading) if resume and o.exists() else None
            if done is not None:
                note(done)
            else:
                tasks.append((i, (str(p), str(o), settings, reading, selector(settings.method), embedder)))
        if on_start is not None:
            on_start(len(tasks), len(inputs.files) - len(tasks) + len(inputs.skipped))
        runner: Any = None
        remaining = {i: args[0] for i, args in tasks}
        try:
            if tasks:
                if scheduler is not None:
                    from keyposes.batch._dask import DaskRunner

                    runner = DaskRunner(run_clip, scheduler, jobs)
                elif in_process:
                    runner = _InProcess()
                else:
                    runner = SupervisedPool(run_clip, min(jobs, len(tasks)), timeout=timeout)
                for index, rec in runner.results(tasks):
                    remaining.pop(index, None)
                    if rec.status != "ok":
                        # a record left by an earlier run (of an older input) must not outlive this failure
                        with contextlib.suppress(FileNotFoundError):
                            outs[index].unlink()
                    note(rec)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            stops.hold()
            in_flight = runner.running() if runner is not None else []
            if runner is not None:
                runner.close()
            if interrupted:
                for index in in_flight:
                    note(failure(remaining.pop(index), "interrupted", "stopped by Ctrl-C before it finished"))
                builder.counts["not_started"] = len(remaining)
            cleaned += clean_temporary_files(out_dir)  # a worker killed mid-write leaves one
            status = "interrupted" if interrupted else "complete"
            summary = {
                "status": status,
                **builder.to_json(),
                "cleaned_temporary_files": [str(p) for p in cleaned],
                "seconds": round(time.time() - started, 3),
                **identity,
            }
            from keyposes.outputs import dumps

            written = [
                atomic_write_text(out_dir / "summary.json", dumps(summary) + "\n"),
                write_csv_from_ledger(out_dir / LEDGER, out_dir / "summary.csv"),
            ]
            names = ("n_clips", "n_done", "n_resumed", "n_failed", "n_not_started", "n_skipped")
            counts = {k: summary[k] for k in names}
            manifest.update(status=status, finished=time.time(), **counts)
            atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return BatchRun(summary, out_dir, interrupted, (out_dir / MANIFEST, out_dir / LEDGER, *written))
