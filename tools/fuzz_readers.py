"""Fuzzer for the readers: every case is a clean read or a one-line FormatError, nothing else.

Two generators. ``structure`` writes each case from the format's grammar with a hostile
choice at random fields (:mod:`fuzz_structured`: BVH and ASF/AMC text, C3D from a small
writer with re-typed and hostile numeric parameters and pointers). ``mutation`` mutates
seeds: the bundled clip, two small hand-made files, C3D files the small writer builds
(every layout and storage), and every BVH, ASF/AMC and C3D file under ``../shared/data``
when present, so a checkout alone has seeds for every format. Text seeds are cut to their header and first
frames, so a case costs milliseconds and mutations land in the header as often as in the
data. Each case is a seed put through one to four mutations (byte flips, inserted and
deleted ranges, tokens replaced by hostile ones such as ``1e309``, ``nan``, ``٣``, ``9_3``
or a number of 5000 digits, lines duplicated, deep nesting, truncation, for C3D 16-bit
patches in the header and parameter section) and is read with :func:`keyposes.io.read`.

Cases run in persistent worker processes (one interpreter reads hundreds of cases, so the
import cost is paid once), each under an address-space limit (``RLIMIT_AS``) and watched for
a per-case time limit in CPU seconds of the worker (wall seconds where ``/proc`` is missing;
a worker blocked for 20 times the limit is stopped too), so that a busy machine does not make
time-outs. A worker that dies, overruns its memory or time is restarted and its
death is charged to the case it was reading. The outcomes per format:

- ``clean``: a Motion came back and is consistent (finite values for skeletal data, shapes,
  positive finite frame time and unit, finite frame rate and duration, a summary that is
  JSON without nulls, joint or marker positions in cm within the length limit, computed
  with numpy's warnings as errors);
- ``format_error``: :class:`keyposes.errors.FormatError` of one line (a message of several
  lines counts as ``other``);
- ``other``: any other exception (numpy's RuntimeWarnings count, as errors), or a Motion
  that is not consistent; type and a sample message are kept;
- ``signal``, ``timeout``, ``memory``: the worker was killed by a signal, overran the time
  limit, or ran out of its address space (MemoryError, or a native abort under the limit).

Run: ``python tools/fuzz_readers.py --cases 20000 --formats bvh asfamc c3d --generators
mutation structure --out benchmarks/results/fuzz_readers.txt``. A case is reproduced with
``--reproduce FORMAT INDEX --seed S --generators G``, which writes it to the current folder.
Cases are deterministic in (seed, format, generator, index).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import re
import selectors
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fuzz_structured  # noqa: E402 (beside this file)

REPO = Path(__file__).resolve().parents[1]
import fuzz_amass  # noqa: E402 (beside this file)

GENERATOR_NAMES = ("mutation", "structure")
SHARED = REPO.parent / "shared" / "data"
FORMATS = ("bvh", "asfamc", "c3d", "fbx", "amass")
KEEP_FRAMES = 12  # motion lines (BVH) or frames (AMC) kept from each seed

TINY_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 4 5 6 0 10 0 7 8 9
1.5 2.5 3.5 4.5 5.5 6.5 0 0.1 0 7.5 8.5 9.5
"""

TINY_ASF = """:version 1.10
:name T
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx ry rz
    limits (-180 180)
           (-180 180)
           (-180 180)
  end
  begin
     id 2
     name b
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
    dof rz
  end
:hierarchy
  begin
    root a
    a b
  end
"""

TINY_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
a 90 0 0
b 5
2
root 1 2 3 0 0 90
a 0 10 20
b -5
"""

# Tokens that broke or could break a lenient number parser.
HOSTILE = [
    "1e309",
    "-1e309",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e-400",
    "9_37216",
    "1_0",
    "٣",
    "٤٠",
    "１２",
    "²",
    "0x1A",
    "1,5",
    "--1",
    "+",
    ".",
    "e5",
    "1e",
    "",
    " ",
    "\t",
    "9" * 5000,
    "-" + "9" * 400,
    "0",
    "-0",
    "00000000000000000000001",
    "1" * 19,
    "4294967297",
    "-1",
    "65535",
    "1e308",
    "-1e308",
    "\u00a0",
    "\x0b",
    "{",
    "}",
    "JOINT",
    "ROOT",
    "End",
    "Site",
    "OFFSET",
    "CHANNELS",
    "MOTION",
    "Frames:",
    "begin",
    "end",
    ":root",
    ":bonedata",
    ":hierarchy",
    "root",
    "#",
    "\x00",
    "\xff",
    "é",
    "\ufeff",
]
BENIGN = [
    lambda r: str(r.randint(-5, 5)),
    lambda r: f"{r.uniform(-1e3, 1e3):.6f}",
    lambda r: f"{r.uniform(-1, 1):.3e}",
    lambda r: str(r.choice([1e300, -1e300, 1e-300, 3e306, 1e200])),
    lambda r: str(r.randint(0, 10**6)),
]
_TOKEN = re.compile(rb"[^\s]+")


def _cut_bvh(text: str) -> str:
    head, sep, rest = text.partition("Frame Time:")
    if not sep:
        return text
    lines = rest.split("\n")
    motion = [line for line in lines[1:] if line.strip()][:KEEP_FRAMES]
    head = re.sub(r"Frames:\s*\d+", f"Frames: {len(motion)}", head)
    return head + sep + lines[0] + "\n" + "\n".join(motion) + "\n"


def _cut_amc(text: str) -> str:
    out, frames = [], 0
    for line in text.splitlines():
        if line.strip().isdigit():
            frames += 1
            if frames > KEEP_FRAMES:
                break
        out.append(line)
    return "\n".join(out) + "\n"


def seeds(fmt: str) -> list[dict[str, bytes]]:
    """Seed files for ``fmt``: each a dict of suffix -> bytes (ASF/AMC: both)."""
    out: list[dict[str, bytes]] = []
    if fmt == "bvh":
        texts = [TINY_BVH, (REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh").read_text()]
        if SHARED.is_dir():
            texts += [p.read_text(encoding="utf-8", errors="replace") for p in sorted(SHARED.rglob("*.bvh"))]
        out = [{".bvh": _cut_bvh(t).encode()} for t in texts]
    elif fmt == "asfamc":
        out = [{".asf": TINY_ASF.encode(), ".amc": TINY_AMC.encode()}]
        if SHARED.is_dir():
            for amc in sorted(SHARED.rglob("*.amc")):
                asf = amc.with_name(amc.stem.split("_")[0] + ".asf")
                if asf.is_file():
                    out.append({".asf": asf.read_bytes(), ".amc": _cut_amc(amc.read_text(errors="replace")).encode()})
    elif fmt == "c3d":
        # Files the small C3D writer builds (every layout and storage), so that a checkout
        # without ../shared fuzzes C3D too; then the real ones, when present.
        out = [{".c3d": data} for data in fuzz_structured.c3d_seeds()]
        if SHARED.is_dir():
            out += [{".c3d": p.read_bytes()} for p in sorted(SHARED.rglob("*.c3d"))]
    elif fmt == "amass":  # synthetic SMPL-family files (tools/fuzz_amass.py)
        out = fuzz_amass.seeds()
    elif fmt == "fbx":
        out = fbx_seeds()
    return out


FBX_SEED_BYTES = 400_000  # the test files below this size: binary 5.0 and 7.4, ASCII 6.1, 7.5 and 7.7


def fbx_seeds() -> list[dict[str, bytes]]:
    """The repository's FBX test files (``tests/data/fbx``) small enough to mutate quickly."""
    folder = REPO / "tests" / "data" / "fbx"
    files = sorted(p for p in folder.glob("*.fbx") if p.stat().st_size <= FBX_SEED_BYTES) if folder.is_dir() else []
    return [{".fbx": p.read_bytes()} for p in files]


def _mutate_text(data: bytes, rng: random.Random) -> bytes:
    choice = rng.randrange(9)
    if choice <= 2:  # replace a token with a hostile one, or a valid number (to reach deeper code)
        tokens = list(_TOKEN.finditer(data))
        if tokens:
            m = rng.choice(tokens)
            new = rng.choice(HOSTILE) if rng.random() < 0.6 else rng.choice(BENIGN)(rng)
            return data[: m.start()] + new.encode("utf-8", "surrogatepass") + data[m.end() :]
    if choice == 3:  # duplicate a line many times
        lines = data.split(b"\n")
        k = rng.randrange(len(lines))
        lines[k:k] = [lines[k]] * rng.choice([1, 2, 50, 2000])
        return b"\n".join(lines)
    if choice == 4:  # delete a line
        lines = data.split(b"\n")
        del lines[rng.randrange(len(lines))]
        return b"\n".join(lines)
    if choice == 5:  # deep nesting / long chains
        at = rng.randrange(len(data) + 1)
        depth = rng.choice([300, 1000, 5000])
        if b"HIERARCHY" in data[:20]:
            block = b"JOINT j\n{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" * depth + b"}\n" * depth
        else:
            block = b"".join(b"b%d b%d\n" % (i, i + 1) for i in range(depth))
        return data[:at] + block + data[at:]
    if choice == 6:  # swap two lines
        lines = data.split(b"\n")
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines)
    return _mutate_bytes(data, rng)


def _mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    buf = bytearray(data)
    choice = rng.randrange(6)
    n = len(buf)
    if n == 0:
        return bytes(rng.randrange(256) for _ in range(8))
    if choice == 0:
        for _ in range(rng.randint(1, 8)):
            buf[rng.randrange(n)] = rng.randrange(256)
    elif choice == 1:  # 16-bit patch with an extreme value: counts, pointers, dimensions
        at = rng.randrange(max(1, n - 1))
        buf[at : at + 2] = rng.choice([0, 1, 0x7FFF, 0x8000, 0xFFFF, rng.randrange(65536)]).to_bytes(2, "little")
    elif choice == 2:  # insert random bytes
        at = rng.randrange(n + 1)
        buf[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    elif choice == 3:  # delete a range
        at = rng.randrange(n)
        del buf[at : at + rng.randint(1, 64)]
    elif choice == 4:  # truncate
        del buf[rng.randrange(n) :]
    else:  # duplicate a range
        at = rng.randrange(n)
        buf[at:at] = buf[at : at + rng.randint(1, 256)]
    return bytes(buf)


def make_case(
    fmt: str, index: int, seed: int, pool: list[dict[str, bytes]], generator: str = "mutation"
) -> dict[str, bytes]:
    """Case ``index`` of ``fmt``, deterministic in (seed, fmt, generator, index).

    ``"mutation"``: a seed with 1 to 4 mutations; ``"structure"``: a file generated from the
    format's grammar with hostile fields (:mod:`fuzz_structured`).
    """
    if generator == "structure":
        return fuzz_structured.GENERATORS[fmt](random.Random(f"{seed}:{fmt}:structure:{index}"))
    rng = random.Random(f"{seed}:{fmt}:{index}")
    case = dict(rng.choice(pool))
    for _ in range(rng.choice([1, 1, 1, 2, 2, 3, 4])):
        key = rng.choice(sorted(case))
        if key.endswith(".npz"):
            case[key] = fuzz_amass.mutate(case[key], rng, _mutate_bytes)
            continue
        binary = key == ".c3d" or (key == ".fbx" and case[key].startswith(b"Kaydara FBX Binary"))
        mutate = _mutate_bytes if binary else _mutate_text
        case[key] = mutate(case[key], rng)
    return case


# --- worker side -----------------------------------------------------------------------------


def _check(motion) -> str | None:
    """Why a returned Motion is inconsistent, or None."""
    import numpy as np

    if not (motion.frame_time > 0 and np.isfinite(motion.frame_time)):
        return f"frame_time {motion.frame_time!r}"
    if not (motion.cm_per_unit > 0 and np.isfinite(motion.cm_per_unit)):
        return f"cm_per_unit {motion.cm_per_unit!r}"
    if not (np.isfinite(motion.fps) and np.isfinite(motion.duration_s)):
        return f"fps {motion.fps!r}, duration {motion.duration_s!r} s"
    from keyposes.io._limits import MAX_LENGTH_CM
    from keyposes.kinematics import joint_positions
    from keyposes.outputs import json_ready

    if json_ready(motion.summary())[1]:
        return f"non-finite numbers in the summary: {json_ready(motion.summary())[1][:3]}"
    if motion.n_frames:
        cm = joint_positions(motion) * motion.cm_per_unit  # numpy warnings are errors here
        if not (np.nan_to_num(np.abs(cm)) <= 256 * MAX_LENGTH_CM).all():
            return "joint or marker positions past the length limit"
    if motion.skeleton is not None:
        if not np.isfinite(motion.values).all():
            return "non-finite channel value"
        if not np.isfinite(motion.skeleton.offsets).all():
            return "non-finite offset"
        if motion.values.shape[1] != motion.skeleton.n_channels:
            return "column count"
    elif motion.values.shape[1] != 3 * (motion.n_markers or 0):
        return "marker columns"
    return None


def read_case(job: dict) -> dict:
    """The outcome of reading one case (``{"path"}``, or ``{"path", "amc"}`` for ASF/AMC)."""
    import warnings

    from keyposes.errors import FormatError
    from keyposes.io import read

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the readers' own warnings (truncated, extra lines)
            warnings.simplefilter("error", RuntimeWarning)  # numpy overflow and invalid values
            motion = (
                read(job["path"], amc=job["amc"])
                if "amc" in job
                else read(job["path"], body_model=job.get("body_model"))
            )
            problem = _check(motion)
        return (
            {"outcome": "clean"}
            if problem is None
            else {"outcome": "other", "type": "invalid Motion", "message": problem}
        )
    except FormatError as exc:
        one_line = "\n" not in str(exc) and "\r" not in str(exc)
        result = (
            {"outcome": "format_error"}
            if one_line
            else {"outcome": "other", "type": "multi-line FormatError", "message": str(exc)[:300]}
        )
        if "compiled FBX reader" in str(exc):  # a crash of ufbx, caught in its child process
            result["engine_crash"] = True
        return result
    except MemoryError:
        return {"outcome": "memory"}
    except BaseException as exc:  # noqa: BLE001 (this is what the fuzzer looks for)
        return {"outcome": "other", "type": type(exc).__name__, "message": str(exc)[:300]}


def worker() -> int:
    """Read case paths from stdin, one JSON line each; answer one JSON line each on stdout."""
    import numpy as np  # noqa: F401 (imported before the first case, not during it)

    from keyposes.io.fbx import warm_up

    warm_up()  # the FBX reader's child process started before the first case, not during it
    out = sys.stdout
    for line in sys.stdin:
        out.write(json.dumps(read_case(json.loads(line))) + "\n")
        out.flush()
    return 0


def recheck(fmt: str, generator: str, indices, seed: int) -> list[dict]:
    """Cases read again one by one in this process, each with the CPU seconds it took: to tell
    a time-out of a busy machine from a slow case (no isolation: for cases already seen to end)."""
    pool = seeds(fmt) if generator == "mutation" else [{}]
    out = []
    with tempfile.TemporaryDirectory(prefix="keyposes-recheck-") as tmp:
        for index in indices:
            paths = {}
            for suffix, data in make_case(fmt, index, seed, pool, generator).items():
                paths[suffix] = str(Path(tmp) / f"case{suffix}")
                Path(paths[suffix]).write_bytes(data)
            job = (
                {"path": paths[".asf"], "amc": paths[".amc"]}
                if ".asf" in paths
                else {"path": next(iter(paths.values()))}
            )
            t0 = time.process_time()
            result = read_case(job)
            out.append({"case": index, **result, "cpu_s": round(time.process_time() - t0, 4)})
    return out


# --- parent side -----------------------------------------------------------------------------


class _Worker:
    def __init__(self, folder: Path, memory_mb: int):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        limit = memory_mb * 2**20

        def limits():
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

        env = dict(
            os.environ,
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
            PYTHONPATH=os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")])),
        )
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            preexec_fn=limits,
            env=env,
            text=True,
            bufsize=1,
        )
        self.case: tuple[str, int] | None = None
        self.started = 0.0

    def send(self, fmt: str, index: int, case: dict[str, bytes]) -> None:
        paths = {}
        for suffix, data in case.items():
            p = self.folder / f"case{suffix}"
            p.write_bytes(data)
            paths[suffix] = str(p)
        job = {"path": paths[".asf"], "amc": paths[".amc"]} if ".asf" in paths else {"path": next(iter(paths.values()))}
        if ".model.npz" in paths:  # an AMASS motion read with its body model
            job = {"path": paths[".npz"], "body_model": paths[".model.npz"]}
        self.case = (fmt, index)
        self.started = time.monotonic()
        self.cpu_started = self.cpu()
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(json.dumps(job) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass  # the worker is already dead: its stdout's EOF charges this case

    def cpu(self) -> float | None:
        """CPU seconds the worker has used (Linux ``/proc``), or None where that cannot be read."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    def overran(self, limit: float) -> bool:
        """Whether the case under way took more than ``limit`` CPU seconds (wall seconds where CPU
        time cannot be read), or 20 times that in wall seconds (a worker blocked, not computing).

        CPU time, so that a busy machine (other jobs on the cores) does not turn slow cases into
        time-outs."""
        wall = time.monotonic() - self.started
        used = self.cpu()
        if used is None or self.cpu_started is None:
            return wall > limit
        return used - self.cpu_started > limit or wall > 20 * limit

    def kill(self) -> int:
        if self.proc.poll() is None:
            self.proc.kill()
        return self.proc.wait()


def run(
    formats,
    cases: int,
    seed: int,
    jobs: int,
    timeout: float,
    memory_mb: int,
    progress: bool = False,
    generators=("mutation",),
    checkpoint=None,
) -> dict:
    """Fuzz each format with ``cases`` cases of each generator; return {name: summary}.

    The name is the format for the mutation cases (``"bvh"``) and ``"<format>:structure"``
    for the grammar-generated ones. ``checkpoint(summary so far)`` is called after each
    campaign and every 500 cases (the campaign under way marked ``"partial"``).
    """
    tmp = Path(tempfile.mkdtemp(prefix="keyposes-fuzz-"))
    summary: dict = {}
    try:
        for generator in generators:
            for fmt in formats:
                name = fmt if generator == "mutation" else f"{fmt}:{generator}"
                pool = seeds(fmt) if generator == "mutation" else [{}]
                if not pool:
                    summary[name] = {"cases": 0, "seeds": 0, "note": "no seed files"}
                    continue
                campaign = _Campaign(fmt, pool, seed, jobs, timeout, memory_mb, tmp, generator)

                def partial(s, name=name):
                    if checkpoint is not None:
                        checkpoint({**summary, name: s})

                summary[name] = campaign.run(cases, progress, partial)
                if generator != "mutation":
                    summary[name]["seeds"] = 0
                if checkpoint is not None:
                    checkpoint(dict(summary))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return summary


class _Campaign:
    """The cases of one format, spread over ``jobs`` persistent workers."""

    def __init__(self, fmt, pool, seed, jobs, timeout, memory_mb, tmp, generator="mutation"):
        self.fmt, self.pool, self.seed, self.timeout = fmt, pool, seed, timeout
        self.generator = generator
        self.memory_mb, self.tmp = memory_mb, tmp
        self.counts: Counter = Counter()
        self.samples: dict[str, dict] = {}
        self.failed: list[int] = []
        self.sel = selectors.DefaultSelector()
        self.workers = [self._spawn(k) for k in range(jobs)]
        self.todo = iter(())  # set by run()

    def _spawn(self, k: int) -> _Worker:
        w = _Worker(self.tmp / f"{self.fmt}-w{k}", self.memory_mb)
        self.sel.register(w.proc.stdout, selectors.EVENT_READ, k)
        return w

    def _feed(self, w: _Worker) -> None:
        index = next(self.todo, None)
        if index is None:
            w.case = None
        else:
            w.send(self.fmt, index, make_case(self.fmt, index, self.seed, self.pool, self.generator))

    def _record(self, index: int, result: dict) -> None:
        outcome = result["outcome"]
        self.counts[outcome] += 1
        if result.get("engine_crash"):
            self.counts["engine_crash"] += 1
        if outcome not in ("clean", "format_error") and len(self.failed) < 200:
            self.failed.append(index)  # every case to reproduce (--reproduce), not one per message
        if outcome == "other":
            self.counts["other:" + result["type"]] += 1
            self.samples.setdefault(f"{result['type']}: {result['message'][:80]}", {"case": index, **result})
        elif outcome in ("signal", "timeout", "memory"):
            self.samples.setdefault(f"{outcome}: {result.get('message', '')}", {"case": index, **result})

    def _restart(self, k: int) -> None:
        self.sel.unregister(self.workers[k].proc.stdout)
        self.workers[k].kill()
        self.workers[k] = self._spawn(k)
        self._feed(self.workers[k])

    def run(self, cases: int, progress: bool, checkpoint=None) -> dict:
        """Run the cases; ``checkpoint(partial summary)`` every 500 cases, for long runs."""
        t0 = time.monotonic()
        self.todo = iter(range(cases))
        for w in self.workers:
            self._feed(w)
        done = 0
        while any(w.case is not None for w in self.workers):
            for key, _ in self.sel.select(timeout=0.2):
                k = key.data
                w = self.workers[k]
                if w.case is None:
                    continue
                index = w.case[1]
                line = w.proc.stdout.readline()
                done += 1
                if line:
                    self._record(index, json.loads(line))
                    self._feed(w)
                    continue
                code = w.kill()  # the worker died while reading this case
                if code < 0:
                    name = signal.Signals(-code).name
                    # Under RLIMIT_AS a native allocation failure ends in SIGABRT (std::bad_alloc).
                    self._record(index, {"outcome": "memory" if name == "SIGABRT" else "signal", "message": name})
                else:
                    self._record(index, {"outcome": "signal", "message": f"exit {code}"})
                self._restart(k)
            now = time.monotonic()
            for k, w in enumerate(self.workers):
                if w.case is not None and now - w.started > self.timeout and w.overran(self.timeout):
                    self._record(w.case[1], {"outcome": "timeout", "message": f"> {self.timeout:g} s of CPU"})
                    done += 1
                    self._restart(k)
            if progress:
                print(f"\r{self.fmt}: {done}/{cases}", end="", file=sys.stderr)
            if checkpoint is not None and done // 500 > getattr(self, "_checked", 0):
                self._checked = done // 500
                checkpoint({**self._summary(done, t0), "partial": True})
        for w in self.workers:
            with contextlib.suppress(BrokenPipeError):
                w.proc.stdin.close()
            w.kill()
        self.sel.close()
        if progress:
            print(file=sys.stderr)
        return self._summary(cases, t0)

    def _summary(self, cases: int, t0: float) -> dict:
        c = self.counts
        return {
            "cases": cases,
            "seeds": len(self.pool),
            "seconds": round(time.monotonic() - t0, 1),
            **{k: c.get(k, 0) for k in ("clean", "format_error", "other", "signal", "timeout", "memory")},
            "engine_crash": c.get("engine_crash", 0),
            "other_by_type": {k[6:]: v for k, v in sorted(c.items()) if k.startswith("other:")},
            "samples": list(self.samples.values())[:20],
            "failed_cases": sorted(self.failed),
        }


def table(summary: dict, args) -> str:
    lines = [
        f"keyposes reader fuzz: seed {args.seed}, {args.cases} cases per format, {args.jobs} workers, "
        f"time limit {args.timeout:g} s, address-space limit {args.memory_mb} MiB per worker",
        "",
        f"{'format':17s} {'seeds':>5s} {'cases':>7s} {'clean':>7s} {'FormatErr':>9s} {'other':>6s} "
        f"{'signal':>6s} {'timeout':>7s} {'memory':>6s} {'seconds':>8s}",
    ]
    for fmt, s in summary.items():
        if not s.get("cases"):
            lines.append(f"{fmt:17s} {s.get('note', '')}")
            continue
        lines.append(
            f"{fmt:17s} {s['seeds']:5d} {s['cases']:7d} {s['clean']:7d} {s['format_error']:9d} "
            f"{s['other']:6d} {s['signal']:6d} {s['timeout']:7d} {s['memory']:6d} {s['seconds']:8.1f}"
            + ("  (under way)" if s.get("partial") else "")
        )
    for fmt, s in summary.items():
        if s.get("engine_crash"):
            lines.append(
                f"  {fmt}: {s['engine_crash']} of the FormatErrors were crashes of the compiled reader "
                "in its child process"
            )
    for fmt, s in summary.items():
        for sample in s.get("samples", []):
            lines.append(
                f"  {fmt} case {sample['case']}: {sample['outcome']} {sample.get('type', '')} "
                f"{sample.get('message', '')[:150]}"
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--formats", nargs="+", default=list(FORMATS), choices=FORMATS)
    parser.add_argument(
        "--generators",
        nargs="+",
        default=list(GENERATOR_NAMES),
        choices=GENERATOR_NAMES,
        help="mutation: seeds with mutations; structure: files generated from the grammar",
    )
    parser.add_argument("--cases", type=int, default=1000, help="cases per format")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per case")
    parser.add_argument("--memory-mb", type=int, default=2048, help="address-space limit per worker")
    parser.add_argument("--out", help="write the table here (and JSON beside it, .json)")
    parser.add_argument("--reproduce", nargs=2, metavar=("FORMAT", "INDEX"), help="write one case to ./")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument(
        "--recheck",
        type=int,
        nargs="*",
        metavar="INDEX",
        help="read these cases (default: all --cases) again in this process, with the CPU "
        "seconds of each: tells a time-out of a busy machine from a slow case",
    )
    args = parser.parse_args(argv)
    if args.worker:
        return worker()
    if args.recheck is not None:
        for fmt in args.formats:
            for generator in args.generators:
                done = recheck(fmt, generator, args.recheck or range(args.cases), args.seed)
                kinds = Counter(r["outcome"] for r in done)
                slowest = max(done, key=lambda r: r["cpu_s"])
                print(
                    f"{fmt}:{generator}: {len(done)} cases, {dict(kinds)}, slowest case {slowest['case']} "
                    f"{slowest['cpu_s']:.3f} CPU s"
                )
        return 0
    if args.reproduce:
        fmt, index = args.reproduce[0], int(args.reproduce[1])
        generator = args.generators[0]
        pool = seeds(fmt) if generator == "mutation" else [{}]
        for suffix, data in make_case(fmt, index, args.seed, pool, generator).items():
            Path(f"case{index}{suffix}").write_bytes(data)
            print(f"case{index}{suffix}")
        return 0

    def checkpoint(so_far: dict) -> None:  # a long run's counts are on disk as it goes
        if args.out:
            Path(args.out).write_text(table(so_far, args))

    summary = run(
        args.formats,
        args.cases,
        args.seed,
        args.jobs,
        args.timeout,
        args.memory_mb,
        progress=not args.quiet and sys.stderr.isatty(),
        generators=args.generators,
        checkpoint=checkpoint,
    )
    text = table(summary, args)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
        Path(args.out).with_suffix(".json").write_text(json.dumps(summary, indent=1, ensure_ascii=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
