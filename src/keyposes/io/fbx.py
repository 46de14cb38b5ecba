"""FBX skeletal animation (binary 7.x, 6.x and 5.0; ASCII 7.x and 6.x) into a Motion.

Engine: the ufbx C library through the ``pufbx`` binding (the optional extra ``fbx``), run
in a child process (:mod:`keyposes.io._fbx_engine`) so that a crash in compiled code on a
hostile file is a :class:`~keyposes.errors.FormatError`, never a dead interpreter. Why
ufbx and not a reader of keyposes' own: see ``docs/formats.md`` (FBX). The frame rate,
unit and axes, which pufbx does not expose, are read by keyposes from the file's
``GlobalSettings`` (:mod:`keyposes.io._fbx_container`, which also refuses a malformed
container with its byte offset or line before ufbx sees it). The skeleton and channels are
derived from ufbx's evaluated transforms by :mod:`keyposes.io._fbx_pose`.

What is read: the nodes with a bone attribute (the skeleton; meshes, materials and skinning
are ignored) and every frame of one take (animation stack) at the file's frame rate, from
the take's start to its end. Positions are in the file's unit (``cm_per_unit`` =
``UnitScaleFactor``, so errors stay in cm) and turned to Y up, Z front (the file's axes
are in ``meta["axes"]``).
"""

from __future__ import annotations

import atexit
import contextlib
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from keyposes.errors import FormatError, MissingExtraError
from keyposes.io import _fbx_container as container
from keyposes.io import _fbx_pose as pose
from keyposes.io._fbx_engine import EngineCrash, EngineProcess, Refused, engine_available
from keyposes.io._text import require_regular_file
from keyposes.motion import Motion, Skeleton

__all__ = [
    "read_fbx",
    "fbx_takes",
    "fbx_settings",
    "fbx_key_times",
    "warm_up",
    "FBXSettings",
    "FBXScaleWarning",
    "FBX_TICKS_PER_SECOND",
]

FBX_TICKS_PER_SECOND = 46186158000
# FbxTime::EMode -> frames per second (0 is "default", which ufbx and Blender take as 24)
_TIME_MODES = {
    0: 24.0,
    1: 120.0,
    2: 100.0,
    3: 60.0,
    4: 50.0,
    5: 48.0,
    6: 30.0,
    7: 30.0,
    8: 30000 / 1001,
    9: 30000 / 1001,
    10: 25.0,
    11: 24.0,
    12: 1000.0,
    13: 24000 / 1001,
    15: 96.0,
    16: 72.0,
    17: 60000 / 1001,
    18: 120000 / 1001,
}
_CUSTOM = 14
# A joint whose world scale differs between axes by more than this (a ratio) is reported:
# the skeleton holds rotation and translation only, so such a scale is not reproduced.
SCALE_SPREAD_WARNING = 1.001
_UNIT_NAMES = {0.1: "mm", 1.0: "cm", 2.54: "in", 100.0: "m"}


class FBXScaleWarning(UserWarning):
    """A joint of the FBX skeleton is scaled non-uniformly; its shape is not kept (positions are)."""


@dataclass(frozen=True)
class FBXSettings:
    """What keyposes reads from an FBX file's header and ``GlobalSettings`` itself.

    Attributes
    ----------
    version : int
        FBX version, e.g. 7400 (7.4), 6100, 5000.
    binary : bool
    creator : str
    fps : float
        Frames per second (``TimeMode``, ``CustomFrameRate``; FBX 5: ``Settings/FrameRate``).
    fps_source : str
        Where the rate came from: ``"TimeMode"``, ``"CustomFrameRate"``, ``"FrameRate"`` or
        ``"default"`` (none stated: 24, as ufbx and Blender assume).
    unit_scale : float
        ``UnitScaleFactor``: centimetres per file unit (1 when absent).
    axes : tuple of int
        (up, up sign, front, front sign, coord, coord sign); axis indices 0 X, 1 Y, 2 Z.
    axes_stated : bool
        Whether the file states its axes (FBX 5 files do not: Y up is assumed).
    """

    version: int
    binary: bool
    creator: str
    fps: float
    fps_source: str
    unit_scale: float
    axes: tuple[int, int, int, int, int, int]
    axes_stated: bool

    @property
    def up_axis(self) -> str:
        """The file's up axis, e.g. ``"+Y"`` or ``"+Z"``."""
        up, sign = self.axes[0], self.axes[1]
        return ("+" if sign >= 0 else "-") + "XYZ"[up]


_engine = EngineProcess()
atexit.register(_engine.close)


def _text(value) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes | bytearray) else str(value)


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{what} is {value!r}, not a number")
    if not math.isfinite(value):
        raise ValueError(f"{what} is not finite")
    return float(value)


def _properties(node: container.FBXNode | None) -> dict[str, list]:
    """``Properties70`` (``P``) or ``Properties60`` (``Property``) of a node: name -> values."""
    out: dict[str, list] = {}
    if node is None:
        return out
    for block, record, skip in (("Properties70", "P", 4), ("Properties60", "Property", 3)):
        props = node.find(block)
        if props is None:
            continue
        for p in props.find_all(record):
            if len(p.props) > skip and isinstance(p.props[0], bytes | str):
                out.setdefault(_text(p.props[0]), p.props[skip:])
    return out


def _settings(version: int | None, root: container.FBXNode) -> FBXSettings:
    header = root.find("FBXHeaderExtension")
    binary = version is not None
    # the header extension's FBXVersion (FBX 5.0 binary files say 3000 in the binary header)
    v = header.find("FBXVersion") if header is not None else None
    if v is not None and v.props and isinstance(v.props[0], int) and not isinstance(v.props[0], bool):
        version = int(v.props[0])
    elif version is None:
        raise ValueError("the ASCII file states no FBXVersion in its FBXHeaderExtension")
    creator_node = (header.find("Creator") if header is not None else None) or root.find("Creator")
    creator = _text(creator_node.props[0]) if creator_node is not None and creator_node.props else ""
    gs = root.find("GlobalSettings")
    objects = root.find("Objects")
    if gs is None and objects is not None:
        gs = objects.find("GlobalSettings")  # FBX 6
    props = _properties(gs)

    def get(name: str, default):
        values = props.get(name)
        if not values:
            return default
        return _number(values[0], f"GlobalSettings {name}")

    fps, source = 24.0, "default"
    if "TimeMode" in props:
        mode = int(get("TimeMode", 0))
        if mode == _CUSTOM:
            fps, source = get("CustomFrameRate", 0.0), "CustomFrameRate"
        elif mode in _TIME_MODES:
            fps, source = _TIME_MODES[mode], "TimeMode"
        else:
            raise ValueError(f"GlobalSettings TimeMode {mode} is not one of FBX's frame rates (0 to 18)")
    else:
        settings = root.find("Settings")  # FBX 5: Settings { FrameRate: "30" }
        rate = settings.find("FrameRate") if settings is not None else None
        if rate is not None and rate.props:
            text = _text(rate.props[0]).strip()
            try:
                fps = float(text)
            except ValueError:
                raise ValueError(f"Settings FrameRate {text[:20]!r} is not a number") from None
            source = "FrameRate"
    if not (math.isfinite(fps) and 0 < fps <= 100000):
        raise ValueError(f"frame rate {fps!r} fps (from {source}) is not a positive rate")
    unit = get("UnitScaleFactor", 1.0)
    if not (unit > 0 and math.isfinite(unit)) or unit > 1e12 or unit < 1e-12:
        raise ValueError(f"GlobalSettings UnitScaleFactor {unit!r} is not a positive scale")
    stated = "UpAxis" in props
    axes = tuple(
        int(get(name, d))
        for name, d in (
            ("UpAxis", 1),
            ("UpAxisSign", 1),
            ("FrontAxis", 2),
            ("FrontAxisSign", 1),
            ("CoordAxis", 0),
            ("CoordAxisSign", 1),
        )
    )
    pose.axis_matrix(*axes)  # three different axes, or ValueError
    return FBXSettings(
        version=version,
        binary=binary,
        creator=creator,
        fps=fps,
        fps_source=source,
        unit_scale=unit,
        axes=axes,  # type: ignore[arg-type]
        axes_stated=stated,
    )


def _container(path: Path, arrays: bool = False) -> tuple[int | None, container.FBXNode]:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read: {exc.strerror or exc}", path=str(path)) from None
    if not data:
        raise FormatError("empty file", path=str(path))
    try:
        return container.parse(data, arrays=arrays)
    except container.ContainerError as exc:
        where = f" at byte {exc.offset}" if exc.offset is not None else ""
        raise FormatError(f"not a readable FBX file{where}: {exc.message}", path=str(path), line=exc.line) from None


def fbx_settings(path) -> FBXSettings:
    """The version, creator, frame rate, unit and axes of an FBX file (no extra needed).

    Examples
    --------
    >>> import keyposes.io.fbx as f, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = pathlib.Path(tmp) / "a.fbx"
    ...     _ = p.write_text('FBXHeaderExtension: { FBXVersion: 7500 }\\n'
    ...                      'GlobalSettings: { Properties70: { P: "TimeMode", "enum", "", "", 6 } }\\n')
    ...     s = f.fbx_settings(p)
    >>> s.version, s.fps, s.unit_scale, s.up_axis
    (7500, 30.0, 1.0, '+Y')
    """
    path = Path(os.fspath(path))
    require_regular_file(path, "FBX file")
    version, root = _container(path)
    try:
        return _settings(version, root)
    except ValueError as exc:
        raise FormatError(str(exc), path=str(path)) from None


def warm_up() -> None:
    """Start the compiled reader's child process now, if the extra is installed (for a process
    that will read many FBX files and should not charge the start to the first one)."""
    if engine_available():
        with contextlib.suppress(EngineCrash, RuntimeError):  # the first read starts it again, says why
            _engine.warm_up()


def _require_engine() -> None:
    if not engine_available():
        raise MissingExtraError("reading FBX needs the ufbx reader (the pufbx package)", extra="fbx")


def _scene(path: Path, take: str | None, fps: float) -> dict:
    _require_engine()
    try:
        return _engine.request(str(path.resolve()), take, fps)
    except EngineCrash as exc:
        raise FormatError(
            f"{exc}; the file is malformed in a way keyposes' own checks did not catch", path=str(path)
        ) from None
    except Refused as exc:
        raise FormatError(str(exc), path=str(path)) from None
    except RuntimeError as exc:
        message = str(exc).splitlines()[0] if str(exc) else "unknown error"
        raise FormatError(f"ufbx cannot read it: {message}", path=str(path)) from None


def _take_frames(begin: float, end: float, fps: float) -> int:
    span = max(0.0, end - begin)
    return int(math.floor(span * fps + 1e-6)) + 1


def fbx_takes(path) -> list[dict]:
    """The takes (animation stacks) of an FBX file: ``name``, ``start_s``, ``end_s``, ``frames``.

    Needs the extra ``fbx``; ``frames`` counts samples at the file's rate, both ends included.
    """
    path = Path(os.fspath(path))
    settings = fbx_settings(path)
    scene = _scene(path, "\x00no take\x00", settings.fps)
    return [
        {"name": n, "start_s": b, "end_s": e, "frames": _take_frames(b, e, settings.fps)} for n, b, e in scene["takes"]
    ]


def _joint_order(parents: np.ndarray, keep: np.ndarray) -> list[int]:
    """Nodes with ``keep`` in depth-first order (children in file order), parents first."""
    children: dict[int, list[int]] = {}
    roots = []
    for i, p in enumerate(parents):
        if p < 0:
            roots.append(i)
        else:
            children.setdefault(int(p), []).append(i)
    order: list[int] = []
    stack = list(reversed(roots))
    seen = 0
    while stack:
        i = stack.pop()
        seen += 1
        if seen > len(parents):
            raise ValueError("the node hierarchy has a cycle")
        if keep[i]:
            order.append(i)
        stack.extend(reversed(children.get(i, [])))
    return order


def read_fbx(path, *, take: str | None = None, length_unit=None) -> Motion:
    """Read the skeleton and one take of an FBX file.

    Parameters
    ----------
    path : str or path-like
        A ``.fbx`` file: binary (FBX 5.0 to 7.7) or ASCII (6.x, 7.x).
    take : str, optional
        The animation stack (take) to read, by name (``keyposes info`` lists them). Default:
        the longest take that animates the skeleton (Mixamo files carry an empty
        ``Take 001`` beside the real one).
    length_unit : str or float, optional
        Overrides the unit the file states (``UnitScaleFactor``): a key of
        :data:`keyposes.units.UNITS` or centimetres per unit.

    Returns
    -------
    Motion
        ``format="fbx"``; one joint per FBX bone (file order, depth first), Euler channels in
        each bone's rotation order, position channels on roots and on bones that move;
        ``n_frames`` = samples of the take at the file's rate, start and end included;
        positions in file units (``cm_per_unit`` from ``UnitScaleFactor``), Y up. ``meta``:
        ``fbx_version``, ``creator``, ``take``, ``takes`` (each take's ``name``, ``start_s``,
        ``end_s``, ``frames``), ``take_start_s``, ``fps_source``,
        ``axes`` (the file's, e.g. ``"up +Z, front -Y"``), ``unit_scale_factor``,
        ``max_scale_spread``.

    Raises
    ------
    MissingExtraError
        Without the extra ``fbx`` (``pip install 'keyposes[fbx]'``).
    FormatError
        A malformed file (byte offset or line), a file ufbx refuses or crashes on, no bones,
        no take animating them, or an unknown ``take`` (the message lists the takes).
    """
    path = Path(os.fspath(path))
    settings = fbx_settings(path)
    fps = settings.fps
    scene = _scene(path, take, fps)
    names = scene["names"]
    parents = scene["parents"]
    bone = scene["bone"]
    takes = scene["takes"]
    take_names = ", ".join(repr(t[0]) for t in takes) or "none"
    if not bone.any():
        raise FormatError(
            "no skeleton: the file has no bones (LimbNode); keyposes reads skeletal animation only", path=str(path)
        )
    if take is not None and scene["take"] < 0:
        raise FormatError(f"no take named {take!r}; the file's takes: {take_names}", path=str(path))
    if scene["take"] < 0:
        raise FormatError(
            f"no skeleton animation: no take animates the {int(bone.sum())} bones (takes: {take_names})", path=str(path)
        )
    name, begin, end = takes[scene["take"]]
    n_frames = _take_frames(begin, end, fps)
    times = begin + np.arange(n_frames) / fps
    try:
        needed = _joint_order(parents, pose.bones_needed(parents, bone))
    except ValueError as exc:
        raise FormatError(str(exc), path=str(path)) from None
    needed_arr = np.array(needed, dtype=np.int64)
    position = {n: i for i, n in enumerate(needed)}
    sub_parents = np.array([position.get(int(parents[n]), -1) for n in needed], dtype=np.int64)
    t, q, s = pose.sample_local(scene, times, needed_arr)
    world = pose.world_matrices(sub_parents, scene["inherit_mode"][needed_arr], t, q, s)
    joints = [n for n in needed if bone[n]]
    joint_cols = np.array([position[n] for n in joints], dtype=np.int64)
    joint_index = {n: i for i, n in enumerate(joints)}
    joint_parents = []
    for n in joints:
        p = int(parents[n])
        while p >= 0 and not bone[p]:
            p = int(parents[p])
        joint_parents.append(joint_index[p] if p >= 0 else -1)
    orders = [pose.BVH_ORDERS[o] if 0 <= o < len(pose.BVH_ORDERS) else "ZYX" for o in scene["rotation_order"][joints]]
    axes = pose.axis_matrix(*settings.axes)
    cm_per_unit, unit_name = settings.unit_scale, _UNIT_NAMES.get(settings.unit_scale, "unknown")
    if length_unit is not None:
        from keyposes.units import resolve_length_unit

        unit_name, cm_per_unit = resolve_length_unit(length_unit)
    rest = scene["rest_world"][np.array(joints, dtype=np.int64)]
    with np.errstate(all="ignore"):
        offsets, channels, values, spread = pose.skeleton_channels(
            world[:, joint_cols], np.array(joint_parents, dtype=np.int64), orders, axes, cm_per_unit, rest
        )
    if not (np.isfinite(values).all() and np.isfinite(offsets).all()):
        raise FormatError(
            "the evaluated transforms are not finite (a zero or infinite scale in the file?)", path=str(path)
        )
    joint_names = _unique([names[n] or f"joint{i}" for i, n in enumerate(joints)])
    skeleton = Skeleton(
        names=tuple(joint_names),
        parents=np.array(joint_parents, dtype=np.int64),
        offsets=offsets,
        channels=tuple(channels),
    )
    if spread > SCALE_SPREAD_WARNING:
        warnings.warn(
            FBXScaleWarning(
                f"{path}: a bone is scaled non-uniformly (axis ratio {spread:.3f}); "
                "joint positions are kept, the bone's shape is not"
            ),
            stacklevel=2,
        )
    up, up_sign, front, front_sign = settings.axes[:4]
    meta = {
        "fbx_version": settings.version,
        "binary": settings.binary,
        "creator": settings.creator,
        "take": name,
        "take_start_s": begin,
        "takes": [{"name": n, "start_s": b, "end_s": e, "frames": _take_frames(b, e, fps)} for n, b, e in takes],
        "fps_source": settings.fps_source,
        "unit_scale_factor": settings.unit_scale,
        "axes": (
            f"up {'+' if up_sign >= 0 else '-'}{'XYZ'[up]}, front {'+' if front_sign >= 0 else '-'}"
            f"{'XYZ'[front]}" + ("" if settings.axes_stated else " (not stated; assumed)")
        ),
        "max_scale_spread": spread,
    }
    return Motion(
        values=values,
        frame_time=1.0 / fps,
        skeleton=skeleton,
        source=str(path),
        format="fbx",
        length_unit=unit_name,
        cm_per_unit=cm_per_unit,
        meta=meta,
    )


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        seen[n] = k + 1
        out.append(n if k == 0 else f"{n}.{k}")
    return out


def fbx_key_times(path) -> dict[str, dict[str, np.ndarray]]:
    """The key times of every animation curve on a model, from the container (no extra needed).

    For checking an FBX written with chosen keys: which frames carry keys, per model and
    property. FBX 7.x only (``AnimationCurve`` objects); FBX 6 keeps its curves in ``Takes``.

    Returns
    -------
    dict
        model name -> {property name (``"Lcl Rotation"``, ``"Lcl Translation"``, ...) ->
        sorted key times in seconds, the union over the property's X, Y and Z curves}.
    """
    path = Path(os.fspath(path))
    require_regular_file(path, "FBX file")
    _, root = _container(path, arrays=True)
    objects = root.find("Objects")
    connections = root.find("Connections")
    if objects is None or connections is None:
        return {}
    curves: dict[int, np.ndarray] = {}
    curve_nodes: set[int] = set()
    models: dict[int, str] = {}
    for obj in objects.children:
        if not obj.props or not isinstance(obj.props[0], int):
            continue
        oid = int(obj.props[0])
        if obj.name == "AnimationCurve":
            kt = obj.find("KeyTime")
            if kt is not None and kt.props and isinstance(kt.props[0], np.ndarray):
                curves[oid] = np.asarray(kt.props[0], dtype=np.float64) / FBX_TICKS_PER_SECOND
        elif obj.name == "AnimationCurveNode":
            curve_nodes.add(oid)
        elif obj.name == "Model" and len(obj.props) > 1:
            models[oid] = _text(obj.props[1]).split("\x00")[0]
    curve_to_node: dict[int, int] = {}
    node_to_model: dict[int, tuple[int, str]] = {}
    for c in connections.find_all("C"):
        if len(c.props) < 3 or not isinstance(c.props[1], int) or not isinstance(c.props[2], int):
            continue
        child, parent = int(c.props[1]), int(c.props[2])
        if child in curves and parent in curve_nodes:
            curve_to_node[child] = parent
        elif child in curve_nodes and parent in models and len(c.props) > 3:
            node_to_model[child] = (parent, _text(c.props[3]))
    out: dict[str, dict[str, np.ndarray]] = {}
    for curve, node in curve_to_node.items():
        if node not in node_to_model:
            continue
        model, prop = node_to_model[node]
        per = out.setdefault(models[model], {})
        per[prop] = np.union1d(per.get(prop, np.empty(0)), curves[curve])
    return out
