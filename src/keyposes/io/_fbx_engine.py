"""The ufbx side of the FBX reader: runs in a child process, never in the user's interpreter.

ufbx (C, through the ``pufbx`` Cython binding) evaluates what an FBX file means: the
transform chain of every node (pre/post rotation, rotation and scaling pivots and offsets,
rotation order, inheritance), and the animation curves of each take (cubic with tangents,
linear, constant keys, layers) baked to translation, rotation quaternion and scale keys.
This module asks it for exactly that and hands it back as plain NumPy arrays; turning it
into a :class:`~keyposes.motion.Motion` is done in the parent (:mod:`keyposes.io._fbx_pose`).

It is a compiled library reading untrusted bytes, so it runs in a child process
(:class:`EngineProcess`): a crash there (a signal, an abort) becomes a
:class:`~keyposes.errors.FormatError` for the file, and the user's interpreter lives on.
One child serves many files (a batch or the fuzz harness pays the start-up once); it is
started on first use and restarted after a crash.

Protocol: the parent writes one pickled request (a dict) to the child's stdin, prefixed by
its 8-byte length; the child answers the same way on a private pipe (its original stdout;
the C library's own prints, if any, go to stderr), ``{"ok": ...}`` or ``{"error": str}``.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from keyposes.io._fbx_pose import bones_needed

__all__ = ["EngineProcess", "EngineCrash", "engine_available", "extract"]

_LEN = struct.Struct("<Q")
# ufbx's bake, by default, samples a key interval at most 32 times (max_keyframe_segments) and
# takes intervals shorter than 1/19.5 s for an exporter's bake, blending their rotations as
# quaternions (minimum_sample_rate). Between sparse linear Euler keys both differ from what FBX
# plays (each Euler channel interpolated): 0.05 to 0.36 cm on keyposes' own sparse FBX exports
# (measured by the FBX export's read-back test). Lifted: every frame of every interval is sampled.
_NO_LIMIT = 1_000_000_000


#: The most frames a take may have at the file's rate (about 2.3 hours at 120 fps). A baked take
#: holds a translation, rotation and scale per animated node and frame, so a hostile stop time
#: must not size the arrays.
MAX_FRAMES = 1_000_000


class Refused(ValueError):
    """A file keyposes refuses itself (not ufbx): the message is the whole reason."""


class EngineCrash(RuntimeError):
    """The child process died while reading a file (the message says how)."""


def engine_available() -> bool:
    """Whether the compiled reader (``pufbx``) is importable in this environment."""
    import importlib.util

    try:
        return importlib.util.find_spec("pufbx") is not None
    except (ImportError, ValueError):  # a broken or blocked installation
        return False


# --- child side ------------------------------------------------------------------------------


def _vec(v) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def _keys(keys, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of a pufbx structured key array; values (n, width)."""
    times = np.asarray(keys["time"], dtype=np.float64)
    value = keys["value"]
    names = ("x", "y", "z", "w")[:width]
    return times, np.stack([np.asarray(value[c], dtype=np.float64) for c in names], axis=-1).reshape(-1, width)


def extract(path: str, take: str | None, rate: float) -> dict:
    """Read ``path`` with ufbx: nodes, rest transforms, takes, and one take baked at ``rate``.

    Parameters
    ----------
    path : str
        The FBX file.
    take : str or None
        The animation stack to bake; ``None``: the longest one that animates a bone (the
        first of equal ones).
    rate : float
        Frames per second of the file; baking samples non-linear curves at this rate.

    Returns
    -------
    dict
        ``names`` (list of str, n_nodes), ``parents`` (int64 (n_nodes,), -1 for the scene
        root), ``bone`` (bool (n_nodes,)), ``rotation_order`` and ``inherit_mode`` (int64
        (n_nodes,), ufbx's enums), ``rest_t``/``rest_q``/``rest_s`` ((n_nodes, 3), (n_nodes,
        4) as (x, y, z, w), (n_nodes, 3): each node's local transform with the pivots folded),
        ``rest_world`` ((n_nodes, 3, 4) ufbx's node-to-world matrices of the rest pose),
        ``takes`` (list of (name, begin_s, end_s)), ``take`` (index of the baked take or
        -1), ``baked`` (dict: node index -> ((t_times, t_values), (r_times, r_values),
        (s_times, s_values))).
    """
    import warnings

    warnings.simplefilter("ignore")  # pufbx warns about enum classes it cannot import
    import pufbx

    scene = pufbx.load_fbx(path)
    nodes = list(scene.nodes)
    index = {int(n.typed_id): i for i, n in enumerate(nodes)}
    names, parents, bone, order, inherit = [], [], [], [], []
    rest_t, rest_q, rest_s, rest_world = [], [], [], []
    for n in nodes:
        names.append(str(n.name))
        parents.append(index[int(n.parent.typed_id)] if n.parent is not None else -1)
        bone.append(n.bone is not None)
        order.append(int(n.rotation_order))
        inherit.append(int(n.inherit_mode))
        lt = n.local_transform
        rest_t.append(_vec(lt.translation))
        q = lt.rotation
        rest_q.append([float(q.x), float(q.y), float(q.z), float(q.w)])
        rest_s.append(_vec(lt.scale))
        m = n.node_to_world
        rest_world.append(np.array(m["v"], dtype=np.float64).reshape(4, 3).T)
    stacks = list(scene.anim_stacks)
    takes = [(str(s.name), float(s.time_begin), float(s.time_end)) for s in stacks]
    out: dict[str, Any] = {
        "names": names,
        "parents": np.array(parents, dtype=np.int64),
        "bone": np.array(bone, dtype=bool),
        "rotation_order": np.array(order, dtype=np.int64),
        "inherit_mode": np.array(inherit, dtype=np.int64),
        "rest_t": np.array(rest_t, dtype=np.float64).reshape(-1, 3),
        "rest_q": np.array(rest_q, dtype=np.float64).reshape(-1, 4),
        "rest_s": np.array(rest_s, dtype=np.float64).reshape(-1, 3),
        "rest_world": np.array(rest_world, dtype=np.float64).reshape(-1, 3, 4),
        "takes": takes,
        "take": -1,
        "baked": {},
    }
    if take is not None:
        wanted = [i for i, t in enumerate(takes) if t[0] == take]
        candidates = wanted[:1]
    else:  # longest first; a stable sort keeps the file's order among equal ones
        candidates = sorted(range(len(takes)), key=lambda i: -(takes[i][2] - takes[i][1]))
    relevant = bones_needed(out["parents"], out["bone"])
    skipped: list[str] = []
    for i in candidates:
        name, begin, end = takes[i]
        span = (end - begin) * rate
        if not (np.isfinite(span) and span < MAX_FRAMES):
            too_long = (
                f"take {name!r} spans {end - begin:.6g} s, {span:.6g} frames at {rate:.6g} fps; "
                f"keyposes reads at most {MAX_FRAMES:,} frames"
            )
            if take is not None:
                raise Refused(too_long)
            skipped.append(too_long)
            continue
        baked = pufbx.bake_anim(
            scene,
            stacks[i].anim,
            resample_rate=float(rate),
            max_keyframe_segments=_NO_LIMIT,
            minimum_sample_rate=_NO_LIMIT,
        )
        keys = {}
        for bn in baked.modified_nodes:
            k = index.get(int(bn.typed_id))
            if k is None or not relevant[k]:
                continue
            keys[k] = (_keys(bn.translation_keys, 3), _keys(bn.rotation_keys, 4), _keys(bn.scale_keys, 3))
        if take is not None or any(_varies(v) for v in keys.values()):
            out["take"], out["baked"] = i, keys
            break
    if out["take"] < 0 and skipped:
        raise Refused(skipped[0])
    return out


def _varies(channels) -> bool:
    return any(len(v) > 1 and np.ptp(v, axis=0).max() > 1e-9 for _, v in channels)


def serve() -> int:
    """The child's loop: requests on stdin, answers on the private pipe (fd 1 at start)."""
    answer = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything the C library prints goes to stderr, not into the protocol
    sys.stdout = sys.stderr
    requests = sys.stdin.buffer
    while True:
        head = requests.read(_LEN.size)
        if len(head) < _LEN.size:
            return 0
        (size,) = _LEN.unpack(head)
        job = pickle.loads(requests.read(size))
        start = time.process_time()
        if job.get("ping"):  # started and ready: pufbx imported
            import pufbx  # noqa: F401

            ready = pickle.dumps({"ok": "ready"})
            answer.write(_LEN.pack(len(ready)) + ready)
            answer.flush()
            continue
        try:
            reply: dict[str, Any] = {"ok": extract(job["path"], job.get("take"), job["rate"])}
        except MemoryError:
            reply = {"error": "out of memory"}
        except Refused as exc:
            reply = {"refused": str(exc)}
        except Exception as exc:  # noqa: BLE001 (every failure of the engine is an answer, not a crash)
            reply = {"error": f"{type(exc).__name__}: {exc}".strip()}
        reply["cpu_s"] = time.process_time() - start
        data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
        answer.write(_LEN.pack(len(data)) + data)
        answer.flush()


# --- parent side -----------------------------------------------------------------------------


class EngineProcess:
    """A child interpreter running :func:`serve`, restarted after a crash; thread-safe."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        #: CPU seconds the child spent on the last request (loading, evaluating, baking)
        self.last_cpu_s = 0.0

    def _start(self) -> subprocess.Popen:
        src = str(Path(__file__).resolve().parents[2])  # the folder holding the keyposes package
        env = dict(
            os.environ,
            PYTHONPATH=os.pathsep.join(filter(None, [src, os.environ.get("PYTHONPATH")])),
            OMP_NUM_THREADS="1",
            OPENBLAS_NUM_THREADS="1",
            PYTHONWARNINGS="ignore",
        )
        return subprocess.Popen(
            [sys.executable, "-c", "import sys; from keyposes.io._fbx_engine import serve; sys.exit(serve())"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
        )

    def warm_up(self) -> None:
        """Start the child now and wait until it has imported the engine (a batch or the fuzz
        harness does this before its first file, so that no file pays the start)."""
        self._ask({"ping": True})

    def request(self, path: str, take: str | None, rate: float) -> dict:
        """The child's answer for one file; raises :class:`EngineCrash` if it died reading it."""
        return self._ask({"path": path, "take": take, "rate": rate})

    def _ask(self, job: dict) -> Any:
        with self._lock:
            if self._proc is None or self._proc.poll() is not None:
                self._proc = self._start()
            proc = self._proc
            assert proc.stdin is not None and proc.stdout is not None
            data = pickle.dumps(job)
            try:
                proc.stdin.write(_LEN.pack(len(data)) + data)
                proc.stdin.flush()
                head = proc.stdout.read(_LEN.size)
                body = proc.stdout.read(_LEN.unpack(head)[0]) if len(head) == _LEN.size else b""
            except (BrokenPipeError, struct.error):
                head, body = b"", b""
            if len(head) < _LEN.size or not body:
                code = proc.wait()
                self._proc = None
                raise EngineCrash(_death(code))
            reply = pickle.loads(body)
            self.last_cpu_s = float(reply.get("cpu_s", 0.0))
        if "refused" in reply:
            raise Refused(reply["refused"])
        if "error" in reply:
            raise RuntimeError(reply["error"])
        return reply["ok"]

    def close(self) -> None:
        with self._lock:
            if self._proc is not None:
                proc, self._proc = self._proc, None
                if proc.stdin is not None:
                    proc.stdin.close()
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                if proc.stdout is not None:
                    proc.stdout.close()


def _death(code: int) -> str:
    if code < 0:
        import signal

        try:
            return f"the compiled FBX reader (ufbx) crashed ({signal.Signals(-code).name})"
        except ValueError:
            return f"the compiled FBX reader (ufbx) was killed by signal {-code}"
    return f"the compiled FBX reader (ufbx) exited with status {code}"
