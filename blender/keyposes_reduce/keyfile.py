"""Reading a keyposes export (``.glb``, ``.gltf``, ``.usda``) without Blender: what the import
operator needs before and after Blender's own importer runs.

* :func:`read_key_file`: the ``keyposes`` record the exporter writes (the clip's rate, the file
  frame of every key) and, for glTF, every animation sampler decoded (times, values and, for
  ``CUBICSPLINE``, the in- and out-tangents), because Blender's glTF importer keeps only the
  values of a cubic sampler.
* :func:`bezier_handles`: Hermite tangents turned into Bezier handles at one third of each
  segment, which makes a Bezier F-curve (whose time is then linear in its parameter) the
  Hermite cubic of the file exactly.

The glTF container is read here with the standard library and NumPy (it is a JSON chunk and a
binary chunk, or JSON with a data URI): Blender ships no glTF reader importable from an
add-on, and pygltflib is not in Blender's Python. Binary USD (``.usdc``, ``.usdz``) needs the
``pxr`` module; Blender builds that ship it get it, others are told to export ``.usda``.

This module imports no ``bpy``, so it is tested in the project's own test suite too.
"""

from __future__ import annotations

import ast
import base64
import json
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["KeyFile", "KeyFileError", "Sampler", "read_key_file", "bezier_handles", "scene_rate"]

SUFFIXES = (".glb", ".gltf", ".usda", ".usdc", ".usdz")
_COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class KeyFileError(ValueError):
    """A file that is not a keyposes export, or is damaged; the message names the file."""


@dataclass(frozen=True)
class Sampler:
    """One glTF animation channel, decoded.

    Attributes
    ----------
    node : str
        The target node's name (Blender's bone name).
    path : str
        ``"rotation"`` or ``"translation"`` (or ``"scale"``).
    interpolation : str
        ``"LINEAR"``, ``"STEP"`` or ``"CUBICSPLINE"``.
    times : ndarray of shape (n_keys,)
        Seconds.
    values, in_tangents, out_tangents : ndarray of shape (n_keys, C)
        glTF order (x y z w for rotations); the tangents (units per second) only for cubic,
        else None.
    """

    node: str
    path: str
    interpolation: str
    times: np.ndarray
    values: np.ndarray
    in_tangents: np.ndarray | None = None
    out_tangents: np.ndarray | None = None


@dataclass(frozen=True)
class KeyFile:
    """What the import operator reads from a keyposes export.

    Attributes
    ----------
    path : Path
    fps : float
        The clip's rate (frames per second).
    first_frame : int
        The file frame of the first key (time 0 / time code 0 of the export).
    keys : tuple of int
        The file frame of every key.
    interpolation : str
        ``"linear"`` or ``"cubic"``.
    samplers : list of Sampler
        glTF only (empty for USD).
    """

    path: Path
    fps: float
    first_frame: int
    keys: tuple[int, ...]
    interpolation: str
    samplers: list[Sampler] = field(default_factory=list)


def scene_rate(fps: float) -> tuple[int, float]:
    """Blender's ``(render.fps, render.fps_base)`` for a rate: ``fps / fps_base == rate``."""
    if not (np.isfinite(fps) and fps > 0):
        raise KeyFileError(f"a frame rate must be a positive number, got {fps!r}")
    whole = max(1, int(round(fps)))
    return whole, whole / float(fps)


def _meta_of(path: Path, record) -> tuple[float, int, tuple[int, ...], str]:
    if not isinstance(record, dict) or "fps" not in record or "keys" not in record:
        raise KeyFileError(f"{path}: not a keyposes export (no keyposes record with fps and keys)")
    try:
        fps = float(record["fps"])
        keys = tuple(int(k) for k in record["keys"])
        first = int(record.get("first_frame", keys[0]))
    except (TypeError, ValueError, IndexError) as exc:
        raise KeyFileError(f"{path}: damaged keyposes record ({exc})") from None
    if len(keys) < 2 or any(b <= a for a, b in zip(keys, keys[1:], strict=False)):
        raise KeyFileError(f"{path}: the keyposes record's keys are not at least two increasing frames")
    scene_rate(fps)
    return fps, first, keys, str(record.get("interpolation", "linear"))


def _gltf_parts(path: Path, data: bytes) -> tuple[dict, bytes | None]:
    if data[:4] == b"glTF":
        if len(data) < 20:
            raise KeyFileError(f"{path}: truncated .glb header (byte {len(data)})")
        _, _, total = struct.unpack_from("<III", data, 0)
        off, doc, blob = 12, None, None
        while off + 8 <= min(total, len(data)):
            length, kind = struct.unpack_from("<II", data, off)
            chunk = data[off + 8:off + 8 + length]
            if len(chunk) != length:
                raise KeyFileError(f"{path}: truncated .glb chunk at byte {off}")
            if kind == 0x4E4F534A:  # JSON
                doc = chunk
            elif kind == 0x004E4942:  # BIN
                blob = chunk
            off += 8 + length
        if doc is None:
            raise KeyFileError(f"{path}: .glb without a JSON chunk")
        text = doc.decode("utf-8", errors="strict")
    else:
        text = data.decode("utf-8", errors="strict")
        blob = None
    try:
        gltf = json.loads(text)
    except json.JSONDecodeError as exc:
        raise KeyFileError(f"{path}: not valid glTF JSON (line {exc.lineno}: {exc.msg})") from None
    if blob is None and gltf.get("buffers"):
        uri = gltf["buffers"][0].get("uri", "")
        if uri.startswith("data:"):
            blob = base64.b64decode(uri.split(",", 1)[1])
        elif uri:
            blob = (path.parent / uri).read_bytes()
    return gltf, blob


def _accessor(path: Path, gltf: dict, blob: bytes | None, index: int) -> np.ndarray:
    acc = gltf["accessors"][index]
    if acc.get("componentType") != 5126:
        raise KeyFileError(f"{path}: accessor {index} is not float32 (keyposes writes float32)")
    view = gltf["bufferViews"][acc["bufferView"]]
    width = _COMPONENTS[acc["type"]]
    start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
    count = int(acc["count"])
    if blob is None or start + 4 * width * count > len(blob):
        raise KeyFileError(f"{path}: accessor {index} runs past the end of the buffer")
    return np.frombuffer(blob, dtype="<f4", count=width * count, offset=start).astype(np.float64).reshape(count, width)


def _gltf(path: Path, data: bytes) -> KeyFile:
    gltf, blob = _gltf_parts(path, data)
    scenes = gltf.get("scenes") or [{}]
    record = (scenes[0].get("extras") or {}).get("keyposes")
    fps, first, keys, interpolation = _meta_of(path, record)
    nodes = gltf.get("nodes", [])
    samplers = []
    for anim in gltf.get("animations", [])[:1]:
        for ch in anim.get("channels", []):
            target = ch.get("target", {})
            s = anim["samplers"][ch["sampler"]]
            times = _accessor(path, gltf, blob, s["input"])[:, 0]
            out = _accessor(path, gltf, blob, s["output"])
            mode = s.get("interpolation", "LINEAR")
            name = nodes[target["node"]].get("name", f"node{target['node']}")
            if mode == "CUBICSPLINE":
                out = out.reshape(len(times), 3, -1)
                samplers.append(Sampler(name, target["path"], mode, times, out[:, 1], out[:, 0], out[:, 2]))
            else:
                samplers.append(Sampler(name, target["path"], mode, times, out))
    return KeyFile(path, fps, first, keys, interpolation, samplers)


_USDA_RECORD = re.compile(r"dictionary\s+keyposes\s*=\s*\{(.*?)\n\s*\}", re.S)
_USDA_ENTRY = re.compile(r"^\s*[\w\[\]]+\s+(\w+)\s*=\s*(.+?)\s*$", re.M)


def _usda(path: Path, text: str) -> KeyFile:
    m = _USDA_RECORD.search(text)
    if m is None:
        raise KeyFileError(f"{path}: not a keyposes export (no customLayerData keyposes record)")
    record = {}
    for name, value in _USDA_ENTRY.findall(m.group(1)):
        try:
            record[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            record[name] = value
    return KeyFile(path, *_meta_of(path, record))


def _usd_binary(path: Path) -> KeyFile:
    try:
        from pxr import Usd
    except ImportError:
        raise KeyFileError(f"{path}: reading binary USD needs the pxr module, which this Blender lacks: "
                           "export a .usda instead") from None
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise KeyFileError(f"{path}: USD could not open this file")
    return KeyFile(path, *_meta_of(path, dict(stage.GetRootLayer().customLayerData).get("keyposes")))


def read_key_file(path) -> KeyFile:
    """The keyposes record (and, for glTF, the samplers) of an export.

    Raises
    ------
    KeyFileError
        One line naming the file: unknown suffix, not a keyposes export, damaged container.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise KeyFileError(f"{path}: unknown key pose file type {path.suffix!r}; expected one of {', '.join(SUFFIXES)}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise KeyFileError(f"{path}: {exc.strerror or exc}") from None
    try:
        if suffix in (".glb", ".gltf"):
            return _gltf(path, data)
        if suffix == ".usda":
            return _usda(path, data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise KeyFileError(f"{path}: not UTF-8 text at byte {exc.start}") from None
    except (KeyError, IndexError, TypeError) as exc:
        raise KeyFileError(f"{path}: damaged glTF ({type(exc).__name__}: {exc})") from None
    return _usd_binary(path)


def bezier_handles(frames, values, in_slopes, out_slopes) -> tuple[np.ndarray, np.ndarray]:
    """Bezier handles that make each segment the Hermite cubic of the keys and slopes.

    A cubic Bezier segment from ``(x_k, y_k)`` to ``(x_{k+1}, y_{k+1})`` with handles at
    ``x_k + d/3`` and ``x_{k+1} - d/3`` (``d = x_{k+1} - x_k``) has ``x`` linear in its
    parameter, so ``y(x)`` is the Hermite cubic with end slopes ``3 (h - y) / d``: the right
    handle of key ``k`` is ``y_k + d m_k / 3`` with its out-slope ``m_k``, the left handle of
    key ``k + 1`` is ``y_{k+1} - d m'_{k+1} / 3`` with its in-slope.

    Parameters
    ----------
    frames : array_like of shape (n_keys,)
        Increasing.
    values, in_slopes, out_slopes : array_like of shape (n_keys,)
        Slopes in value units per frame.

    Returns
    -------
    left, right : ndarray of shape (n_keys, 2)
        ``(frame, value)`` of each key's left and right handle (the ends get the handle of
        their only segment mirrored, which plays no part).
    """
    x = np.asarray(frames, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    a = np.asarray(in_slopes, dtype=np.float64)
    b = np.asarray(out_slopes, dtype=np.float64)
    d = np.diff(x) / 3.0
    d_right = np.append(d, d[-1])
    d_left = np.insert(d, 0, d[0])
    left = np.stack([x - d_left, y - a * d_left], axis=1)
    right = np.stack([x + d_right, y + b * d_right], axis=1)
    return left, right
