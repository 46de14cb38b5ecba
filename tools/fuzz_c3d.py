"""Mutation fuzzer for keyposes' C3D reader.

Usage::

    PYTHONPATH=src python tools/fuzz_c3d.py [SEED_FILE_OR_FOLDER ...] --cases 20000 --seed 1 \
        [--workers 2] [--timeout 10] [--memory-mb 1024] [--keep DIR] [--json OUT]

Each case is a seed file with bytes flipped, patched (with the values that break
parsers: 0, 1, 0x7f, 0x80, 0xff, 16-bit extremes, IEEE and VAX NaN, infinity, huge and
tiny reals), inserted, deleted or cut off, concentrated on the header and the parameter
section where sizes and links live. Cases run in persistent worker processes, each under
``RLIMIT_AS`` and a per-case time limit; a worker that dies (signal, memory) or hangs is
recorded and replaced, so 20,000 cases take minutes. Outcomes:

- ``read``: a clean read whose result is consistent (shape, finite or NaN values);
- ``format_error``: a :class:`keyposes.errors.FormatError` naming the file;
- ``other``: any other exception (or an inconsistent result);
- ``signal``: the worker died (segfault, abort, killed);
- ``timeout``: no answer within ``--timeout`` seconds;
- ``memory``: ``MemoryError`` under the address-space limit.

The goal is zero outcomes other than ``read`` and ``format_error``. ``--keep`` saves the
bytes of every such case. Self-contained on purpose (BVH/ASF have their own fuzzer).
Seeds default to ``../shared/data/c3d/*.c3d`` beside the checkout.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import select
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTCOMES = ("read", "format_error", "other", "signal", "timeout", "memory")

_BYTES = (0x00, 0x01, 0x02, 0x7F, 0x80, 0xFE, 0xFF)
_WORDS = (0, 1, 2, 0x7FFF, 0x8000, 0xFFFF, 0x0200, 0x00FF)
_REALS = (
    struct.pack("<f", float("nan")),
    struct.pack("<f", float("inf")),
    struct.pack("<f", float("-inf")),
    struct.pack("<f", 3.0e38),
    struct.pack("<f", -3.0e38),
    struct.pack("<f", 1e-38),
    struct.pack("<f", 0.0),
    struct.pack("<f", -0.0),
    struct.pack(">f", float("nan")),
    struct.pack(">f", float("inf")),
    b"\x00\x80\x00\x00",  # VAX reserved operand (sign set, exponent 0)
    b"\xff\x7f\xff\xff",  # the largest VAX real
)


def mutate(seed: bytes, rng: random.Random) -> bytes:
    """One to four mutations of ``seed``; offsets favour the header and the parameter section."""
    data = bytearray(seed)
    param_end = min(len(data), max(1024, (data[16] if len(data) > 16 else 2) * 512 + 512))
    for _ in range(rng.choice((1, 1, 2, 2, 3, 4))):
        if not data:
            break
        r = rng.random()
        hot = rng.randrange(min(len(data), param_end)) if rng.random() < 0.85 else rng.randrange(len(data))
        if r < 0.25:
            data[hot] ^= 1 << rng.randrange(8)
        elif r < 0.45:
            data[hot] = rng.choice(_BYTES) if rng.random() < 0.7 else rng.randrange(256)
        elif r < 0.65:  # a two-byte patch: the link, count and size words
            data[hot : hot + 2] = struct.pack(rng.choice("<>") + "H", rng.choice(_WORDS))
        elif r < 0.75:
            data[hot : hot + 4] = rng.choice(_REALS)
        elif r < 0.82:
            data[hot:hot] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
        elif r < 0.89:
            del data[hot : hot + rng.randrange(1, 65)]
        elif r < 0.96:
            del data[rng.randrange(len(data)) :]
        else:
            a, b = sorted(rng.randrange(len(data)) for _ in range(2))
            data[a:a] = data[a : min(b, a + 4096)]  # duplicate a slice
    return bytes(data)


# --- worker -----------------------------------------------------------------------------


def _check(m) -> str | None:
    import numpy as np

    v = m.values
    if v.ndim != 2 or v.shape[1] != 3 * len(m.markers) or v.shape[0] < 1:
        return f"shape {v.shape} for {len(m.markers)} markers"
    if np.isinf(v).any():
        return "infinite value"
    if not (m.frame_time > 0 and np.isfinite(m.frame_time)):
        return f"frame_time {m.frame_time}"
    if not np.isfinite(m.cm_per_unit):
        return "cm_per_unit not finite"
    return None


def _ezc3d_read(path):
    """``--reader ezc3d``: the same cases through ezc3d, any exception counted as a refusal."""
    import ezc3d

    from keyposes.errors import FormatError

    try:
        ezc3d.c3d(str(path))
    except MemoryError:
        raise
    except Exception as exc:
        raise FormatError(f"byte offset ?: {exc}", path=str(path)) from None
    return None


def worker(memory_mb: int, reader: str = "keyposes", tmpdir: str | None = None) -> None:
    """Read cases from stdin (4-byte length + bytes), answer one JSON line each."""
    import resource
    import warnings

    limit = memory_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    sys.path.insert(0, str(ROOT / "src"))
    from keyposes.errors import FormatError
    from keyposes.io.c3d import read_c3d

    warnings.simplefilter("ignore")
    path = Path(tempfile.mkdtemp(prefix="worker_", dir=tmpdir)) / "case.c3d"
    stdin, stdout = sys.stdin.buffer, sys.stdout
    try:
        while True:
            head = stdin.read(4)
            if len(head) < 4:
                return
            (n,) = struct.unpack("<I", head)
            path.write_bytes(stdin.read(n))
            try:
                m = read_c3d(path) if reader == "keyposes" else _ezc3d_read(path)
                problem = None if m is None else _check(m)
                out = {"kind": "read"} if problem is None else {"kind": "other", "what": problem}
            except FormatError as exc:
                ok = exc.path == str(path) and "byte offset" in exc.message
                out = {"kind": "format_error"} if ok else {"kind": "other", "what": "FormatError without offset"}
            except MemoryError:
                out = {"kind": "memory"}
            except Exception as exc:  # recorded as data: the point of the fuzzer
                out = {"kind": "other", "what": f"{type(exc).__name__}: {exc}"[:200]}
            stdout.write(json.dumps(out) + "\n")
            stdout.flush()
    finally:
        path.unlink(missing_ok=True)
        path.parent.rmdir()


# --- parent -----------------------------------------------------------------------------


class Worker:
    def __init__(self, memory_mb: int, reader: str = "keyposes", tmpdir: str | None = None):
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).resolve()),
                "--worker",
                "--memory-mb",
                str(memory_mb),
                "--reader",
                reader,
            ]
            + (["--tmpdir", tmpdir] if tmpdir else []),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )

    def send(self, case: bytes) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(struct.pack("<I", len(case)) + case)
        self.proc.stdin.flush()

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()


def run(
    seeds: list[bytes],
    cases: int,
    seed: int,
    workers: int = 2,
    timeout: float = 10.0,
    memory_mb: int = 1024,
    keep: Path | None = None,
    reader: str = "keyposes",
) -> dict:
    """Run ``cases`` mutations of ``seeds``; returns counts per outcome and the failures."""

    def case(i: int) -> bytes:  # made when sent, from (seed, i) alone: any case can be remade
        rng = random.Random(seed * 1_000_003 + i)
        return mutate(rng.choice(seeds), rng)

    next_case = 0
    retry: list[tuple[int, bytes]] = []
    tmp = tempfile.mkdtemp(prefix="fuzz_c3d_")  # removed at the end, also what killed workers leave
    counts: Counter[str] = Counter()
    failures: list[dict] = []
    pool = [Worker(memory_mb, reader, tmp) for _ in range(max(1, workers))]
    busy: dict[int, tuple[Worker, int, bytes, float]] = {}
    started = time.monotonic()

    def finish(i: int, data: bytes, kind: str, what: str = "") -> None:
        counts[kind] += 1
        if kind not in ("read", "format_error"):
            failures.append({"case": i, "kind": kind, "what": what})
            if keep is not None:
                keep.mkdir(parents=True, exist_ok=True)
                (keep / f"case{i:06d}_{kind}.c3d").write_bytes(data)

    try:
        while next_case < cases or retry or busy:
            for w in list(pool):
                if (next_case < cases or retry) and w.proc.pid not in busy:
                    if retry:
                        i, data = retry.pop()
                    else:
                        i, data = next_case, case(next_case)
                        next_case += 1
                    try:
                        w.send(data)
                    except BrokenPipeError:
                        retry.append((i, data))
                        w.kill()
                        pool[pool.index(w)] = Worker(memory_mb, reader, tmp)
                        continue
                    busy[w.proc.pid] = (w, i, data, time.monotonic())
            readable = {w.proc.stdout.fileno(): w for w, *_ in busy.values() if w.proc.stdout is not None}
            ready, _, _ = select.select(list(readable), [], [], 0.5)
            for fd in ready:
                w = readable[fd]
                _, i, data, _ = busy.pop(w.proc.pid)
                assert w.proc.stdout is not None
                line = w.proc.stdout.readline()
                if line:
                    out = json.loads(line)
                    finish(i, data, out["kind"], out.get("what", ""))
                    continue
                code = w.proc.wait()
                finish(i, data, "memory" if code == -9 else "signal", f"exit {code}")
                pool[pool.index(w)] = Worker(memory_mb, reader, tmp)
            now = time.monotonic()
            for pid, (w, i, data, t0) in list(busy.items()):
                if now - t0 > timeout:
                    busy.pop(pid)
                    w.kill()
                    finish(i, data, "timeout", f"> {timeout} s")
                    pool[pool.index(w)] = Worker(memory_mb, reader, tmp)
    finally:
        for w in pool:
            if w.proc.stdin is not None:
                w.proc.stdin.close()
            try:
                w.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                w.kill()
        shutil.rmtree(tmp, ignore_errors=True)
    return {
        "cases": cases,
        "seed": seed,
        "seeds": len(seeds),
        "seconds": round(time.monotonic() - started, 1),
        "counts": {k: counts.get(k, 0) for k in OUTCOMES},
        "failures": failures[:50],
    }


def seed_files(paths: list[str]) -> list[Path]:
    if not paths:
        paths = [str(ROOT.parent / "shared" / "data" / "c3d")]
    files: list[Path] = []
    for p in map(Path, paths):
        files += sorted(q for q in p.rglob("*") if q.suffix.lower() == ".c3d" and q.is_file()) if p.is_dir() else [p]
    return [f for f in files if f.stat().st_size > 0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seeds", nargs="*", help="seed .c3d files or folders (default ../shared/data/c3d)")
    ap.add_argument("--cases", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds per case")
    ap.add_argument("--memory-mb", type=int, default=1024, help="RLIMIT_AS of each worker")
    ap.add_argument("--max-seed-bytes", type=int, default=4 << 20, help="skip larger seed files")
    ap.add_argument("--keep", type=Path, help="save the bytes of every case that is neither read nor refused")
    ap.add_argument("--json", type=Path, help="write the counts here")
    ap.add_argument(
        "--reader",
        choices=("keyposes", "ezc3d"),
        default="keyposes",
        help="ezc3d: run the same cases through ezc3d, for comparison",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tmpdir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.memory_mb, args.reader, args.tmpdir)
        return 0
    files = [f for f in seed_files(args.seeds) if f.stat().st_size <= args.max_seed_bytes]
    if not files:
        print("no seed files", file=sys.stderr)
        return 2
    result = run(
        [f.read_bytes() for f in files],
        args.cases,
        args.seed,
        args.workers,
        args.timeout,
        args.memory_mb,
        args.keep,
        args.reader,
    )
    text = json.dumps(result, indent=1)
    if args.json:
        args.json.write_text(text + "\n")
    print(json.dumps({k: result[k] for k in ("cases", "seeds", "seconds", "counts")}))
    for f in result["failures"][:10]:
        print(f, file=sys.stderr)
    bad = sum(v for k, v in result["counts"].items() if k not in ("read", "format_error"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
