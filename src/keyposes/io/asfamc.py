"""Acclaim ASF (skeleton) + AMC (motion) reader, converted to a BVH-style :class:`Motion`.

The conversion (see ``docs/kinematics.md``):

* One joint per ASF segment, the root first, then the bones depth-first in ``:hierarchy``
  order. A joint sits at the *start* of its bone, so a bone's offset from its parent is the
  parent's ``direction * length`` (zero below the root); a bone without children gets an
  ``End Site`` at its own ``direction * length``. Directions are in world (rest) axes, so
  the offsets are too.
* A bone's rotation relative to its parent, in those world-aligned axes, is
  ``L = C M C^-1``: ``C`` is the bone's ``axis`` rotation and ``M`` the AMC rotation, both
  composed in the ASF axis order (``axis ... XYZ`` means rotate about X, then Y, then Z, i.e.
  ``Rz @ Ry @ Rx``), degrees of freedom the bone lacks being zero.
* ``L`` is written as BVH Euler channels ``Zrotation Yrotation Xrotation`` (``R = Rz Ry Rx``,
  as in the CMU BVH conversions) on every joint, bones without degrees of freedom included, so a
  CMU skeleton gives the same 96-column layout as the CMU BVH files. The root also gets
  ``Xposition Yposition Zposition`` from the AMC ``TX TY TZ``.
* Lengths stay in ASF units; ``cm_per_unit`` is ``2.54 / length`` (Acclaim lengths are inches
  times the ``:units length`` factor: CMU's 0.45 gives 5.644 cm per unit).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from keyposes.errors import FormatError
from keyposes.motion import Motion, Skeleton
from keyposes.rotations import euler_to_quat, quat_conj, quat_mul, quat_to_euler

__all__ = ["read_asfamc", "read_asf", "AsfSkeleton", "BVH_ROTATION_ORDER"]

BVH_ROTATION_ORDER = "ZYX"
_ROT_DOF = {"rx": "X", "ry": "Y", "rz": "Z"}
_POS_DOF = {"tx": "X", "ty": "Y", "tz": "Z"}
_INCH_CM = 2.54


@dataclass
class _Bone:
    name: str
    line: int
    direction: np.ndarray | None = None
    length: float | None = None
    axis: np.ndarray | None = None
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()
    children: list[str] = field(default_factory=list)
    parent: str | None = None


@dataclass(frozen=True)
class AsfSkeleton:
    """What an ASF file says, kept for the AMC conversion.

    Attributes
    ----------
    skeleton : Skeleton
        The BVH-style skeleton (root first, joints at bone starts, ASF length units).
    order : tuple of str
        Joint names in skeleton order.
    dof : dict of str to tuple of str
        Each segment's AMC value layout (root: the ``:root order`` tokens, e.g. ``TX``..``RZ``,
        lower-cased; bones: their ``dof`` tokens).
    axis_quats : ndarray of shape (n_joints, 4)
        ``C`` of each joint (root: its ``orientation``), (w, x, y, z).
    axis_orders : tuple of str
        Each joint's ASF axis order (e.g. ``"XYZ"``: X applied first).
    length_scale : float
        The ``:units length`` factor (1 if absent).
    angle_unit : str
        ``"deg"`` or ``"rad"``, for ``axis`` / ``orientation`` values.
    units : dict
        The ``:units`` section as read.
    """

    skeleton: Skeleton
    order: tuple[str, ...]
    dof: dict
    axis_quats: np.ndarray
    axis_orders: tuple[str, ...]
    length_scale: float
    angle_unit: str
    units: dict


# Bytes no text file holds: C0 controls other than tab, line feed, vertical tab, form
# feed and carriage return (0x1a, the old DOS end-of-file mark, is tolerated), and DEL.
_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x19\x1b-\x1f\x7f]")
_QUOTE_LIMIT = 40


def _quote(text, limit: int = _QUOTE_LIMIT) -> str:
    """``repr(text)``, cut to about ``limit`` characters (escapes counted), for messages."""
    text = str(text)
    r = repr(text)
    if len(r) <= limit:
        return r
    keep = ""
    for ch in text:
        if len(repr(keep + ch)) > limit:
            break
        keep += ch
    return f"{keep!r}... ({len(text)} characters)"


def _line_of_offset(raw: bytes, offset: int) -> int:
    head = raw[:offset]
    return head.count(b"\n") + head.count(b"\r") - head.count(b"\r\n") + 1


def _lines(path, kind: str):
    """(1-based line number, stripped text) of non-blank, non-comment lines.

    ``kind`` ("ASF skeleton" or "AMC motion") names the expected content in errors. Binary
    content (a NUL or another control byte, or mostly non-ASCII bytes that are not UTF-8)
    is refused up front; other text that is not UTF-8 is read as Latin-1.
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read file: {exc.strerror or exc}", path=str(path)) from exc
    expected = f"expected {kind} text"
    nul = raw.find(b"\0")
    if nul >= 0:
        raise FormatError(
            f"NUL byte at byte offset {nul}: this is a binary file, {expected}",
            path=str(path), line=_line_of_offset(raw, nul),
        )
    control = _CONTROL.search(raw)
    if control:
        at = control.start()
        raise FormatError(
            f"control byte 0x{raw[at]:02x} at byte offset {at}: this is a binary file, {expected}",
            path=str(path), line=_line_of_offset(raw, at),
        )
    try:
        text = raw.decode("ascii") if raw.isascii() else raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        high = len(raw) - len(raw.translate(None, bytes(range(0x80, 0x100))))
        if high > 0.2 * len(raw):
            raise FormatError(
                f"byte 0x{raw[exc.start]:02x} at byte offset {exc.start} is not UTF-8 text and "
                f"{100 * high / len(raw):.0f} % of the bytes are not ASCII: this is a binary file, {expected}",
                path=str(path), line=_line_of_offset(raw, exc.start),
            ) from None
        text = raw.decode("latin-1")  # an 8-bit text file (e.g. an accented comment)
    # Lines end at LF, CRLF or a lone CR, numbered as an editor numbers them.
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    out = []
    for n, raw_line in enumerate(text.split("\n"), start=1):
        s = raw_line.strip()
        if s and not s.startswith("#"):
            out.append((n, s))
    return out


def _floats(tokens, path, line, what, count=None):
    if count is not None and len(tokens) != count:
        raise FormatError(f"expected {count} numbers for {what}, found {len(tokens)}", path=path, line=line)
    try:
        return np.array([float(t) for t in tokens])
    except ValueError:
        raise FormatError(f"expected numbers for {what}, found {_quote(' '.join(tokens))}", path=path, line=line) from None


def _axis_order(token, path, line):
    t = token.upper()
    if len(t) != 3 or sorted(t) != ["X", "Y", "Z"]:
        raise FormatError(f"expected an axis order such as XYZ, found {_quote(token)}", path=path, line=line)
    return t


def _acclaim_quat(angles_xyz_deg, axis_order):
    """Rotation of angles about X, Y, Z applied in ``axis_order`` (first letter first).

    Applying X, then Y, then Z to column vectors is the matrix ``Rz @ Ry @ Rx``: intrinsic
    Euler in the reversed order.
    """
    a = np.asarray(angles_xyz_deg, dtype=np.float64)
    idx = ["XYZ".index(c) for c in reversed(axis_order)]
    return euler_to_quat(a[..., idx], axis_order[::-1])


def read_asf(asf_path) -> AsfSkeleton:
    """Read an ASF skeleton file.

    Parameters
    ----------
    asf_path : str or Path

    Returns
    -------
    AsfSkeleton

    Raises
    ------
    FormatError
        Missing ``:root``, ``:bonedata`` or ``:hierarchy``, a bone without direction or length,
        non-numeric values, a hierarchy naming an unknown segment, or a segment left unattached.
    """
    path = str(asf_path)
    lines = _lines(path, "ASF skeleton")
    section = None
    units: dict = {}
    root = {"order": None, "axis": "XYZ", "position": np.zeros(3), "orientation": np.zeros(3), "line": None}
    bones: dict[str, _Bone] = {}
    bone: _Bone | None = None
    seen = set()
    hierarchy_lines = []
    for n, s in lines:
        tok = s.split()
        if s.startswith(":"):
            section = tok[0][1:].lower()
            seen.add(section)
            if section == "root":
                root["line"] = n
            if section in ("name", "version") or section not in ("units", "root", "bonedata", "hierarchy"):
                continue
            if len(tok) > 1 and section == "units":
                tok = tok[1:]
            else:
                continue
        key = tok[0].lower()
        if section == "units":
            units[key] = tok[1] if len(tok) > 1 else ""
            if key == "length" or key == "mass":
                _floats(tok[1:], path, n, f"units {key}", 1)
        elif section == "root":
            if key == "order":
                root["order"] = tuple(t.lower() for t in tok[1:])
                root["order_line"] = n
            elif key == "axis":
                root["axis"] = _axis_order(tok[1] if len(tok) > 1 else "", path, n)
            elif key in ("position", "orientation"):
                root[key] = _floats(tok[1:], path, n, f"root {key}", 3)
        elif section == "bonedata":
            if key == "begin":
                bone = _Bone(name="", line=n)
            elif key == "end":
                if bone is None:
                    raise FormatError("'end' without 'begin'", path=path, line=n)
                if not bone.name:
                    raise FormatError("bone has no name", path=path, line=bone.line)
                if bone.direction is None or bone.length is None:
                    raise FormatError(f"bone {_quote(bone.name)} needs a direction and a length", path=path, line=bone.line)
                if bone.axis is None:
                    bone.axis = np.zeros(3)
                if bone.name in bones or bone.name == "root":
                    raise FormatError(f"bone {_quote(bone.name)} defined twice", path=path, line=bone.line)
                bones[bone.name] = bone
                bone = None
            elif bone is None:
                raise FormatError(f"expected 'begin' in :bonedata, found {_quote(s)}", path=path, line=n)
            elif key == "name":
                if len(tok) != 2:
                    raise FormatError("expected 'name <bone>'", path=path, line=n)
                bone.name = tok[1]
            elif key == "direction":
                bone.direction = _floats(tok[1:], path, n, "direction", 3)
            elif key == "length":
                bone.length = float(_floats(tok[1:], path, n, "length", 1)[0])
            elif key == "axis":
                if len(tok) != 5:
                    raise FormatError("expected 'axis <x> <y> <z> <order>'", path=path, line=n)
                bone.axis = _floats(tok[1:4], path, n, "axis", 3)
                bone.axis_order = _axis_order(tok[4], path, n)
            elif key == "dof":
                dof = tuple(t.lower() for t in tok[1:])
                bad = [d for d in dof if d not in _ROT_DOF]
                if bad:
                    raise FormatError(
                        f"unsupported degree of freedom {_quote(bad[0])} (only rx, ry, rz are read)", path=path, line=n
                    )
                if len(set(dof)) != len(dof):
                    raise FormatError("repeated degree of freedom", path=path, line=n)
                bone.dof = dof
            # id, limits and their continuation lines, bodymass, cofmass: not needed for motion
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy_lines.append((n, tok))
    for need in ("root", "bonedata", "hierarchy"):
        if need not in seen:
            raise FormatError(f"missing :{need} section", path=path, line=None)
    if bone is not None:
        raise FormatError("bone block without 'end'", path=path, line=bone.line)
    if root["order"] is None:
        raise FormatError("the :root section has no 'order' line", path=path, line=root["line"])
    bad = [t for t in root["order"] if t not in ("tx", "ty", "tz", "rx", "ry", "rz")]
    if bad:
        raise FormatError(f"unknown root order token {_quote(bad[0])}", path=path, line=root["order_line"])

    children: dict[str, list[str]] = {"root": []}
    for b in bones:
        children[b] = []
    parent_of: dict[str, str] = {}
    for n, tok in hierarchy_lines:
        par = tok[0]
        if par not in children:
            raise FormatError(f"hierarchy names unknown segment {_quote(par)}", path=path, line=n)
        for c in tok[1:]:
            if c not in bones:
                raise FormatError(f"hierarchy names unknown bone {_quote(c)}", path=path, line=n)
            if c in parent_of:
                raise FormatError(f"bone {_quote(c)} has two parents", path=path, line=n)
            parent_of[c] = par
            children[par].append(c)

    order: list[str] = []
    parents: list[int] = []

    def visit(name, parent_index):
        order.append(name)
        parents.append(parent_index)
        me = len(order) - 1
        for c in children[name]:
            visit(c, me)

    visit("root", -1)
    missing = [b for b in bones if b not in order]
    if missing:
        raise FormatError(f"bone {_quote(missing[0])} is not attached to the hierarchy", path=path, line=bones[missing[0]].line)

    angle_unit = units.get("angle", "deg").lower()
    to_deg = 1.0 if angle_unit.startswith("deg") else 180.0 / np.pi
    offsets = np.zeros((len(order), 3))
    end_sites = []
    axis_quats = np.zeros((len(order), 4))
    axis_orders = []
    channels = []
    for j, name in enumerate(order):
        if name == "root":
            offsets[j] = root["position"]
            axis_quats[j] = _acclaim_quat(root["orientation"] * to_deg, root["axis"])
            axis_orders.append(root["axis"])
            channels.append(("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"))
            continue
        b = bones[name]
        par = order[parents[j]]
        if par != "root":
            pb = bones[par]
            offsets[j] = pb.direction * pb.length
        if not children[name]:
            end_sites.append((j, b.direction * b.length))
        axis_quats[j] = _acclaim_quat(b.axis * to_deg, b.axis_order)
        axis_orders.append(b.axis_order)
        channels.append(("Zrotation", "Yrotation", "Xrotation"))
    skeleton = Skeleton(
        names=tuple(order),
        parents=np.array(parents),
        offsets=offsets,
        channels=tuple(channels),
        end_sites=tuple(end_sites),
    )
    dof = {"root": root["order"]}
    dof.update({name: b.dof for name, b in bones.items()})
    length = float(units.get("length", 1.0))
    return AsfSkeleton(
        skeleton=skeleton,
        order=tuple(order),
        dof=dof,
        axis_quats=axis_quats,
        axis_orders=tuple(axis_orders),
        length_scale=length,
        angle_unit=angle_unit,
        units=units,
    )


def _read_amc(path, asf: AsfSkeleton):
    """Per-segment value arrays {name: (n_frames, n_dof)}, the first frame number, and degrees flag."""
    lines = _lines(path, "AMC motion")
    degrees = True
    body_start = 0
    for i, (n, s) in enumerate(lines):
        if s.startswith(":"):
            key = s.split()[0].upper()
            if key == ":RADIANS":
                degrees = False
            body_start = i + 1
            continue
        break
    width = {name: len(d) for name, d in asf.dof.items()}
    needed = [name for name in asf.order if width[name] > 0]
    frames: list[dict] = []
    numbers: list[int] = []
    current: dict | None = None
    frame_line = None

    def close():
        if current is not None:
            lacking = [b for b in needed if b not in current]
            if lacking:
                raise FormatError(
                    f"frame {numbers[-1]} has no values for {_quote(lacking[0])}", path=path, line=frame_line
                )
            frames.append(current)

    for n, s in lines[body_start:]:
        tok = s.split()
        if len(tok) == 1 and tok[0].lstrip("-").isdigit():
            close()
            num = int(tok[0])
            if numbers and num != numbers[-1] + 1:
                raise FormatError(f"expected frame {numbers[-1] + 1}, found {num}", path=path, line=n)
            numbers.append(num)
            current = {}
            frame_line = n
            continue
        if current is None:
            raise FormatError(f"expected a frame number, found {_quote(s)}", path=path, line=n)
        name = tok[0]
        if name not in width:
            raise FormatError(f"segment {_quote(name)} is not in the skeleton", path=path, line=n)
        if name in current:
            raise FormatError(f"segment {_quote(name)} appears twice in frame {numbers[-1]}", path=path, line=n)
        current[name] = _floats(tok[1:], path, n, f"{_quote(name)} ({width[name]} degrees of freedom)", width[name])
    close()
    if not frames:
        raise FormatError("no frames", path=path, line=None)
    data = {}
    for name in needed:
        data[name] = np.array([f[name] for f in frames])
    return data, numbers[0], degrees


def read_asfamc(asf_path, amc_path, *, length_unit=None, frame_time: float = 1.0 / 120.0) -> Motion:
    """Read an ASF skeleton and an AMC motion as a BVH-style :class:`Motion`.

    Parameters
    ----------
    asf_path, amc_path : str or Path
    length_unit : str or float, optional
        A key of ``keyposes.units.UNITS`` or centimetres per unit, overriding the unit the ASF
        states (``2.54 / length`` cm per unit; named ``"cmu"`` when ``length`` is 0.45).
    frame_time : float, default 1/120
        Seconds per frame (AMC files carry no rate; CMU captured at 120 fps).

    Returns
    -------
    Motion
        ``format="asfamc"``; values of shape (n_frames, 6 + 3 (n_joints - 1)): root
        ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``, then
        ``Zrotation Yrotation Xrotation`` of every bone, degrees and ASF length units.
        ``meta`` holds the ASF units, the first AMC frame number and the source files.

    Raises
    ------
    FormatError
        Malformed ASF (see :func:`read_asf`) or AMC: a segment not in the skeleton, a wrong
        number of values, a non-numeric value, a missing segment or a skipped frame number.
    """
    asf = read_asf(asf_path)
    amc = str(amc_path)
    data, first, degrees = _read_amc(amc, asf)
    to_deg = 1.0 if degrees else 180.0 / np.pi
    skeleton = asf.skeleton
    n_frames = next(iter(data.values())).shape[0]
    values = np.zeros((n_frames, skeleton.n_channels))
    starts = skeleton.channel_offsets()
    for j, name in enumerate(asf.order):
        dof = asf.dof[name]
        if not dof:
            continue  # C I C^-1 = I: the zero channels already say so
        vals = data[name]
        angles = np.zeros((n_frames, 3))
        for k, d in enumerate(dof):
            if d in _ROT_DOF:
                angles[:, "XYZ".index(_ROT_DOF[d])] = vals[:, k] * to_deg
            else:
                values[:, starts[j] + "XYZ".index(_POS_DOF[d])] = vals[:, k]
        c = asf.axis_quats[j]
        m = _acclaim_quat(angles, asf.axis_orders[j])
        local = quat_mul(quat_mul(c, m), quat_conj(c))
        rot_cols = starts[j] + (3 if name == "root" else 0) + np.arange(3)
        values[:, rot_cols] = quat_to_euler(local, BVH_ROTATION_ORDER)

    name, cm = _length_unit(asf.length_scale, length_unit, path=str(asf_path))
    return Motion(
        values=values,
        frame_time=float(frame_time),
        skeleton=skeleton,
        source=amc,
        format="asfamc",
        length_unit=name,
        cm_per_unit=cm,
        reference_frame=None,
        meta={
            "asf": str(asf_path),
            "amc": amc,
            "asf_units": dict(asf.units),
            "amc_first_frame": first,
            "bvh_rotation_order": BVH_ROTATION_ORDER,
        },
    )


def _length_unit(length_scale, length_unit, *, path):
    if length_unit is not None:
        from keyposes.units import resolve_length_unit

        return resolve_length_unit(length_unit, path=path)
    if not length_scale > 0:
        raise FormatError(f"':units length' must be positive, found {length_scale}", path=path)
    # Acclaim lengths are inches times the length factor
    cm = _INCH_CM / length_scale
    for name, value in (("cmu", _INCH_CM / 0.45), ("in", _INCH_CM)):
        if np.isclose(cm, value, rtol=1e-6):
            return name, value
    return "custom", cm
