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

One module (its text layer in `_asf_text`): the two files are read together (an AMC line is checked against
the ASF bones it names, with the line number of either file in every error), and the strict
number and structure checks are most of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from keyposes.errors import FormatError, SettingsError
from keyposes.io._asf_text import acclaim_quat, axis_order, floats_at, text_lines
from keyposes.io._limits import MAX_LENGTH_CM, first_too_long, frame_time_problem
from keyposes.io._text import MAX_DEPTH, MAX_JOINTS, parse_int, quote
from keyposes.motion import Motion, Skeleton
from keyposes.rotations import quat_conj, quat_mul, quat_to_euler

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
    lines : dict of str to int
        The line of each segment's definition (``"root"``: its ``:root`` line), for messages.
    """

    skeleton: Skeleton
    order: tuple[str, ...]
    dof: dict
    axis_quats: np.ndarray
    axis_orders: tuple[str, ...]
    length_scale: float
    angle_unit: str
    units: dict
    lines: dict = field(default_factory=dict)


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
    lines, last_line = text_lines(path, "ASF skeleton")
    section = None
    units: dict = {}
    length_scale = 1.0
    root: dict[str, Any] = {
        "order": None,
        "axis": "XYZ",
        "position": np.zeros(3),
        "orientation": np.zeros(3),
        "line": None,
    }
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
                value = float(floats_at(tok[1:], path, n, f"units {key}", 1)[0])
                if key == "length":
                    if not (value > 0 and np.isfinite(_INCH_CM / value)):
                        raise FormatError(
                            f"':units length' must be positive (and 2.54 / length finite), found {tok[1]}",
                            path=path,
                            line=n,
                        )
                    length_scale = value
            elif key == "angle" and not units[key].lower().startswith(("deg", "rad")):
                raise FormatError(f"expected ':units angle deg' or 'rad', found {quote(units[key])}", path=path, line=n)
        elif section == "root":
            if key == "order":
                root["order"] = tuple(t.lower() for t in tok[1:])
                root["order_line"] = n
            elif key == "axis":
                root["axis"] = axis_order(tok[1] if len(tok) > 1 else "", path, n)
            elif key in ("position", "orientation"):
                root[key] = floats_at(tok[1:], path, n, f"root {key}", 3)
        elif section == "bonedata":
            if key == "begin":
                bone = _Bone(name="", line=n)
            elif key == "end":
                if bone is None:
                    raise FormatError("'end' without 'begin'", path=path, line=n)
                if not bone.name:
                    raise FormatError("bone has no name", path=path, line=bone.line)
                if bone.direction is None or bone.length is None:
                    raise FormatError(
                        f"bone {quote(bone.name)} needs a direction and a length", path=path, line=bone.line
                    )
                if bone.axis is None:
                    bone.axis = np.zeros(3)
                if bone.name in bones or bone.name == "root":
                    raise FormatError(f"bone {quote(bone.name)} defined twice", path=path, line=bone.line)
                if len(bones) >= MAX_JOINTS:
                    raise FormatError(
                        f"more than {MAX_JOINTS} bones; at most {MAX_JOINTS} are read "
                        "(real skeletons have a few hundred at most)",
                        path=path,
                        line=bone.line,
                    )
                bones[bone.name] = bone
                bone = None
            elif bone is None:
                raise FormatError(f"expected 'begin' in :bonedata, found {quote(s)}", path=path, line=n)
            elif key == "name":
                if len(tok) != 2:
                    raise FormatError("expected 'name <bone>'", path=path, line=n)
                bone.name = tok[1]
            elif key == "direction":
                bone.direction = floats_at(tok[1:], path, n, "direction", 3)
            elif key == "length":
                bone.length = float(floats_at(tok[1:], path, n, "length", 1)[0])
            elif key == "axis":
                if len(tok) != 5:
                    raise FormatError("expected 'axis <x> <y> <z> <order>'", path=path, line=n)
                bone.axis = floats_at(tok[1:4], path, n, "axis", 3)
                bone.axis_order = axis_order(tok[4], path, n)
            elif key == "dof":
                dof = tuple(t.lower() for t in tok[1:])
                bad = [d for d in dof if d not in _ROT_DOF]
                if bad:
                    raise FormatError(
                        f"unsupported degree of freedom {quote(bad[0])} (only rx, ry, rz are read)", path=path, line=n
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
            raise FormatError(f"missing :{need} section (the file ends without one)", path=path, line=last_line)
    if bone is not None:
        raise FormatError("bone block without 'end'", path=path, line=bone.line)
    if root["order"] is None:
        raise FormatError("the :root section has no 'order' line", path=path, line=root["line"])
    bad = [t for t in root["order"] if t not in ("tx", "ty", "tz", "rx", "ry", "rz")]
    if bad:
        raise FormatError(f"unknown root order token {quote(bad[0])}", path=path, line=root["order_line"])

    children: dict[str, list[str]] = {"root": []}
    for bone_name in bones:
        children[bone_name] = []
    parent_of: dict[str, str] = {}
    for n, tok in hierarchy_lines:
        par = tok[0]
        if par not in children:
            raise FormatError(f"hierarchy names unknown segment {quote(par)}", path=path, line=n)
        for c in tok[1:]:
            if c not in bones:
                raise FormatError(f"hierarchy names unknown bone {quote(c)}", path=path, line=n)
            if c in parent_of:
                raise FormatError(f"bone {quote(c)} has two parents", path=path, line=n)
            parent_of[c] = par
            children[par].append(c)

    # Depth-first from the root with an explicit stack (a chain of 5000 bones must not
    # exhaust Python's recursion), refusing chains deeper than the BVH reader reads.
    order: list[str] = []
    parents: list[int] = []
    hierarchy_line = {c: n for n, tok in hierarchy_lines for c in tok[1:]}
    stack: list[tuple[str, int, int]] = [("root", -1, 0)]
    while stack:
        name, parent_index, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise FormatError(
                f"bone {quote(name)} is {depth} bones below the root; at most {MAX_DEPTH} are read",
                path=path,
                line=hierarchy_line[name],
            )
        order.append(name)
        parents.append(parent_index)
        me = len(order) - 1
        stack.extend((c, me, depth + 1) for c in reversed(children[name]))
    attached = set(order)
    missing = [b for b in bones if b not in attached]
    if missing:
        raise FormatError(
            f"bone {quote(missing[0])} is not attached to the hierarchy", path=path, line=bones[missing[0]].line
        )

    angle_unit = units.get("angle", "deg").lower()
    to_deg = 1.0 if angle_unit.startswith("deg") else 180.0 / np.pi
    offsets = np.zeros((len(order), 3))
    end_sites: list[tuple[int, np.ndarray]] = []
    axis_quats = np.zeros((len(order), 4))
    axis_orders = []
    channels: list[tuple[str, ...]] = []
    # Directions and lengths are finite, but their product may still overflow (1e200 * 1e200);
    # the check below names the bone instead of numpy warning here.
    with np.errstate(over="ignore", invalid="ignore"):
        for j, name in enumerate(order):
            if name == "root":
                offsets[j] = root["position"]
                axis_quats[j] = acclaim_quat(root["orientation"] * to_deg, root["axis"])
                axis_orders.append(root["axis"])
                channels.append(("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"))
                continue
            b = bones[name]
            # Every bone was checked at its 'end' line to have a direction, a length and an axis.
            assert b.direction is not None and b.length is not None and b.axis is not None
            par = order[parents[j]]
            if par != "root":
                pb = bones[par]
                assert pb.direction is not None and pb.length is not None
                offsets[j] = pb.direction * pb.length
            if not children[name]:
                end_sites.append((j, b.direction * b.length))
            axis_quats[j] = acclaim_quat(b.axis * to_deg, b.axis_order)
            axis_orders.append(b.axis_order)
            channels.append(("Zrotation", "Yrotation", "Xrotation"))
        bad_offset = ~np.isfinite(offsets).all(axis=1)
        bad_axis = ~np.isfinite(axis_quats).all(axis=1)
        bad_site = [j for j, o in end_sites if not np.isfinite(o).all()]
    if bad_offset.any() or bad_axis.any() or bad_site:
        # A joint's offset is its parent's direction * length (the root's: its position); its
        # axis and an End Site's offset are its own.
        if bad_axis.any():
            name = order[int(np.argmax(bad_axis))]
        elif bad_offset.any():
            j = int(np.argmax(bad_offset))
            name = order[parents[j]] if j > 0 else "root"
        else:
            name = order[bad_site[0]]
        line = bones[name].line if name in bones else root["line"]
        raise FormatError(
            f"{quote(name)}: direction * length, or the axis converted to degrees, overflows the float64 range",
            path=path,
            line=line,
        )
    skeleton = Skeleton(
        names=tuple(order),
        parents=np.array(parents),
        offsets=offsets,
        channels=tuple(channels),
        end_sites=tuple(end_sites),
    )
    dofs: dict[str, tuple[str, ...]] = {"root": root["order"]}
    dofs.update({name: b.dof for name, b in bones.items()})
    length = length_scale
    return AsfSkeleton(
        skeleton=skeleton,
        order=tuple(order),
        dof=dofs,
        axis_quats=axis_quats,
        axis_orders=tuple(axis_orders),
        length_scale=length,
        angle_unit=angle_unit,
        units=units,
        lines={"root": root["line"], **{name: b.line for name, b in bones.items()}},
    )


def _read_amc(path, asf: AsfSkeleton):
    """Per-segment value arrays {name: (n_frames, n_dof)}, the first frame number, and degrees flag."""
    lines, last_line = text_lines(path, "AMC motion")
    degrees = True
    body_start = 0
    for i, (_n, s) in enumerate(lines):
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
    frame_lines: list[int] = []
    numbers: list[int] = []
    current: dict | None = None
    frame_line = 0  # the line of the frame number being read (set before any frame is closed)

    def close():
        if current is not None:
            lacking = [b for b in needed if b not in current]
            if lacking:
                raise FormatError(
                    f"frame {numbers[-1]} has no values for {quote(lacking[0])}", path=path, line=frame_line
                )
            frames.append(current)
            frame_lines.append(frame_line)

    for n, s in lines[body_start:]:
        tok = s.split()
        num = parse_int(tok[0], signed=True) if len(tok) == 1 else None
        if num is not None:
            close()
            if numbers and num != numbers[-1] + 1:
                raise FormatError(f"expected frame {numbers[-1] + 1}, found {num}", path=path, line=n)
            numbers.append(num)
            current = {}
            frame_line = n
            continue
        if current is None:
            raise FormatError(f"expected a frame number, found {quote(s)}", path=path, line=n)
        name = tok[0]
        if name not in width:
            raise FormatError(f"segment {quote(name)} is not in the skeleton", path=path, line=n)
        if name in current:
            raise FormatError(f"segment {quote(name)} appears twice in frame {numbers[-1]}", path=path, line=n)
        current[name] = floats_at(tok[1:], path, n, f"{quote(name)} ({width[name]} degrees of freedom)", width[name])
    close()
    if not frames:
        raise FormatError(
            "file ends without a frame (expected a frame number, then one line per segment)", path=path, line=last_line
        )
    data = {}
    for name in needed:
        data[name] = np.array([f[name] for f in frames])
    return data, numbers[0], degrees, frame_lines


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
    data, first, degrees, frame_lines = _read_amc(amc, asf)
    to_deg = 1.0 if degrees else 180.0 / np.pi
    skeleton = asf.skeleton
    n_frames = next(iter(data.values())).shape[0]
    values = np.zeros((n_frames, skeleton.n_channels))
    starts = skeleton.channel_offsets()
    # Finite values in radians may still overflow when turned into degrees (|x| > 3e306):
    # the check after the loop names the frame instead of warning here.
    with np.errstate(over="ignore", invalid="ignore"):
        _convert(asf, data, values, starts, to_deg)
    if not np.isfinite(values).all():
        f = int(np.argmin(np.isfinite(values).all(axis=1)))
        raise FormatError(
            f"frame {first + f}: a value overflows the float64 range when converted to degrees",
            path=amc,
            line=frame_lines[f],
        )

    from keyposes.units import UnitDetection, rest_extent

    name, cm = _length_unit(asf.length_scale, length_unit)
    _check_lengths(asf, values, frame_lines, first, cm, str(asf_path), amc)
    if (problem := frame_time_problem(float(frame_time))) is not None:
        raise SettingsError(f"{amc}: frame_time: {problem}")
    extent = rest_extent(skeleton)
    detection = UnitDetection(
        name, cm, "given" if length_unit is not None else "stated", "high", extent=extent, height_cm=extent * cm
    )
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
            "length_unit_detection": detection.as_dict(),
        },
    )


def _check_lengths(
    asf: AsfSkeleton, values, frame_lines, first: int, cm_per_unit: float, asf_path: str, amc_path: str
) -> None:
    """Refuse a bone or root translation past :data:`~keyposes.io._limits.MAX_LENGTH_CM`, at its line."""
    sk = asf.skeleton

    def refuse(what: str, value: float, path: str, line) -> FormatError:
        return FormatError(
            f"{what} is {value:g} file units, {value * cm_per_unit:g} cm: more than "
            f"{MAX_LENGTH_CM:g} cm, beyond any capture",
            path=path,
            line=line,
        )

    bad = first_too_long(sk.offsets, cm_per_unit)
    if bad is not None:
        j = bad[0]
        segment = asf.order[sk.parents[j]] if j > 0 else "root"  # a joint's offset is its parent bone
        raise refuse(f"{quote(segment)}: direction * length", float(sk.offsets[bad]), asf_path, asf.lines.get(segment))
    for j, offset in sk.end_sites:
        bad = first_too_long(offset, cm_per_unit)
        if bad is not None:
            raise refuse(
                f"{quote(asf.order[j])}: direction * length", float(offset[bad]), asf_path, asf.lines.get(asf.order[j])
            )
    bad = first_too_long(values[:, :3], cm_per_unit)  # the root's translation channels
    if bad is not None:
        raise refuse(
            f"the root translation of frame {first + bad[0]}", float(values[bad]), amc_path, frame_lines[bad[0]]
        )


def _convert(asf: AsfSkeleton, data, values, starts, to_deg) -> None:
    """Fill ``values`` (n_frames, n_channels) with BVH channels from the AMC ``data``."""
    n_frames = values.shape[0]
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
        m = acclaim_quat(angles, asf.axis_orders[j])
        local = quat_mul(quat_mul(c, m), quat_conj(c))
        rot_cols = starts[j] + (3 if name == "root" else 0) + np.arange(3)
        values[:, rot_cols] = quat_to_euler(local, BVH_ROTATION_ORDER)


def _length_unit(length_scale, length_unit):
    """(name, cm per unit); ``read_asf`` has checked that ``length_scale`` is positive and finite."""
    if length_unit is not None:
        from keyposes.units import resolve_length_unit

        return resolve_length_unit(length_unit)
    # Acclaim lengths are inches times the length factor
    cm = _INCH_CM / length_scale
    for name, value in (("cmu", _INCH_CM / 0.45), ("in", _INCH_CM)):
        if np.isclose(cm, value, rtol=1e-6):
            return name, value
    return "custom", cm
