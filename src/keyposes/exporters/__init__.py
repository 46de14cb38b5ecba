"""Export key poses as keys: glTF 2.0 (``.glb``, ``.gltf``), USD (``.usda``, ``.usdc``, ``.usdz``) and FBX.

::

    import keyposes
    from keyposes.exporters import export

    motion = keyposes.read("walk.bvh")
    summary = export(motion, [1, 40, 81, 120, 343], "walk_keys.glb")

``keys`` are file frame indices (rows of ``motion.values``, as in the ``keys`` of an
extraction's JSON record); the export covers ``keys[0] .. keys[-1]``, with ``keys[0]`` at
time 0. Only the keys are written: every animated channel has one sample per key and nothing
in between. ``interpolation="linear"`` plays exactly keyposes' slerp rebuild (rotations
slerped, translations lerped) in an engine that follows the glTF specification
(``target="spec"``), and its nlerp rebuild in Blender (``target="blender"``: Blender's glTF
importer makes one F-curve per quaternion component), so the centimetre errors keyposes
reports for the matching ``--rebuild`` are the errors the target shows; ``"cubic"`` (glTF
only) writes ``CUBICSPLINE`` samplers with tangents fitted by least squares to the frames
between the keys. FBX (``.fbx``, binary 7.4, written by keyposes itself) has Euler curves
only: it plays keyposes' ``euler`` (channel) rebuild (``target="spec"``; Blender's FBX importer
turns the curves into quaternion keys, nlerp), and the export reports that error and its gap
to the slerp rebuild. See ``docs/export.md``.

The optional dependencies (``pip install 'keyposes[export]'``) are imported only here, when a
file is written; FBX needs none.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from keyposes.axes import y_up_motion
from keyposes.clip import NO_POSITIONS
from keyposes.errors import MissingExtraError, SettingsError
from keyposes.exporters._pose import INTERPOLATIONS, KeyPoses, MarkerKeys, key_poses, marker_keys, segments
from keyposes.io._atomic import atomic_write_bytes, check_writable
from keyposes.motion import Motion

__all__ = [
    "BLENDER_CUBIC",
    "EXPORT_SUFFIXES",
    "INTERPOLATIONS",
    "TARGETS",
    "check_export",
    "export",
    "played_positions",
    "rebuild_for",
]

#: Who plays the file: an engine that follows the glTF specification (slerp), or Blender
#: (its glTF importer turns quaternion keys into per-component F-curves: nlerp).
TARGETS = ("spec", "blender")
#: What ``export --target blender --interpolation cubic`` says (one line).
BLENDER_CUBIC = (
    "Blender's glTF importer cannot play cubic keys as written: it keeps the values and drops "
    "the tangents (automatic Bezier handles instead); use linear, or the add-on, which writes "
    "the fitted handles itself"
)


def rebuild_for(target: str, suffix: str = "") -> str:
    """The rebuild a target plays linear keys with.

    ``"nlerp"`` for Blender (its glTF and FBX importers both make quaternion F-curves),
    ``"euler"`` for an FBX (``suffix=".fbx"``) elsewhere (FBX has Euler curves only, each
    interpolated on its own), ``"slerp"`` else.
    """
    if target not in TARGETS:
        raise SettingsError(f"unknown target {target!r}; choose one of {', '.join(TARGETS)}")
    if target == "blender":
        return "nlerp"
    return "euler" if str(suffix).lower() == ".fbx" else "slerp"


EXPORT_SUFFIXES = (".glb", ".gltf", ".usda", ".usdc", ".usdz", ".fbx")
_NEEDS = {
    ".glb": ("pygltflib", "pygltflib"),
    ".gltf": ("pygltflib", "pygltflib"),
    ".usda": ("pxr", "usd-core"),
    ".usdc": ("pxr", "usd-core"),
    ".usdz": ("pxr", "usd-core"),
}


def _require(module: str, package: str, path: Path) -> None:
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(
            f"writing {path.suffix} needs {package}, which is not installed", extra="export"
        ) from None


def _meta(motion: Motion, keys: np.ndarray, interpolation: str, target: str = "spec") -> dict:
    from keyposes.versions import version

    return {
        "name": Path(motion.source).stem if motion.source else "keys",
        "source": None if motion.source is None else str(motion.source),
        "format": motion.format,
        "fps": float(motion.fps),
        "frame_time": float(motion.frame_time),
        "first_frame": int(keys[0]),
        "keys": [int(k) for k in keys],
        "time_of_key": "(key - first_frame) * frame_time seconds",
        "length_unit": motion.length_unit,
        "cm_per_unit": float(motion.cm_per_unit),
        "written_in": "metres",
        "interpolation": interpolation,
        "target": target,
        "keyposes_version": version(),
    }


def played_positions(
    poses: KeyPoses | MarkerKeys, interpolation: str = "linear", *, target: str = "spec"
) -> np.ndarray:
    """What an engine plays from the exported keys at every frame of the span, in cm.

    Parameters
    ----------
    poses : KeyPoses or MarkerKeys
        From :func:`keyposes.exporters._pose.key_poses` / ``marker_keys``.
    interpolation : {"linear", "cubic"}
        ``"linear"``: slerp (``target="spec"``) or nlerp (``"blender"``) / lerp. ``"cubic"``:
        glTF ``CUBICSPLINE`` with the fitted tangents, rotations normalised after evaluation
        (as the specification says; Blender's importer does not play this, see
        :data:`BLENDER_CUBIC`).
    target : {"spec", "blender"}

    Returns
    -------
    ndarray of shape (n_span, n_joints or n_markers, 3)
        World positions, centimetres (float64: the float32 rounding of the file adds
        well under 0.001 cm).
    """
    from keyposes.exporters._tangents import evaluate_cubic, fit_tangents

    rows = poses.keys - poses.keys[0]
    n_span = int(rows[-1] + 1)
    t_query = np.arange(n_span) * poses.frame_time

    def cubic(key_values, frame_values):
        flat = frame_values.reshape(n_span, -1)
        a, b = fit_tangents(rows, flat, poses.frame_time)
        return evaluate_cubic(poses.times, flat[rows], a, b, t_query).reshape(frame_values.shape)

    if isinstance(poses, MarkerKeys):
        if interpolation == "cubic":
            return cubic(poses.positions, poses.frame_positions) * 100.0
        seg, a = segments(rows, n_span)
        p0, p1 = poses.positions[seg], poses.positions[seg + 1]
        return ((1.0 - a)[:, None, None] * p0 + a[:, None, None] * p1) * 100.0
    if interpolation == "cubic":
        q = cubic(poses.rotations, poses.frame_rotations)
        t = cubic(poses.translations, poses.frame_translations)
    else:
        q, t = poses.play_linear(rebuild_for(target))
    return poses.positions_cm(q, t)


def _original_cm(poses: KeyPoses | MarkerKeys) -> np.ndarray:
    if isinstance(poses, MarkerKeys):
        return poses.frame_positions * 100.0
    return poses.positions_cm(poses.frame_rotations, poses.frame_translations)


def check_export(motion: Motion, path, *, interpolation: str = "linear", target: str = "spec") -> Path:
    """Check that ``motion`` can be exported to ``path`` before any work is done.

    Everything :func:`export` refuses for the target (suffix, interpolation, a skeleton where
    the format needs one, the optional package) is refused here, so a command can check its
    output before it spends time on the keys.

    Parameters
    ----------
    motion : Motion
    path : str or path-like
    interpolation : {"linear", "cubic"}

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    SettingsError, MissingExtraError
        As :func:`export`.

    Examples
    --------
    >>> import keyposes as kp
    >>> check_export(kp.read(kp.sample_path()), "walk.abc")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    keyposes.errors.SettingsError: walk.abc: unknown export type '.abc'; expected one of .glb, ...
    """
    path = Path(os.fspath(path))
    suffix = path.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise SettingsError(
            f"{path}: unknown export type {path.suffix or '(no suffix)'!r}; "
            f"expected one of {', '.join(EXPORT_SUFFIXES)}"
        )
    if interpolation not in INTERPOLATIONS:
        raise SettingsError(f"unknown interpolation {interpolation!r}; choose one of {', '.join(INTERPOLATIONS)}")
    rebuild_for(target)
    is_usd = suffix.startswith(".usd")
    if is_usd and motion.skeleton is None:
        raise SettingsError(
            f"{path}: USD export writes a UsdSkel skeleton and this clip has none (marker data): "
            "export it as .glb or .gltf"
        )
    if motion.skeleton is not None and not motion.positions_known:
        raise SettingsError(f"{path}: an export moves bones, and these have no lengths; {NO_POSITIONS}")
    if is_usd and interpolation == "cubic":
        raise SettingsError(
            f"{path}: USD time samples are interpolated linearly only: use --interpolation linear, or a .glb for cubic"
        )
    if suffix == ".fbx" and motion.skeleton is None:
        raise SettingsError(
            f"{path}: FBX export writes a skeleton of limb nodes and this clip has none (marker data): "
            "export it as .glb or .gltf"
        )
    if suffix == ".fbx" and interpolation == "cubic":
        raise SettingsError(
            f"{path}: FBX export writes linear keys only: use --interpolation linear, or a .glb for cubic"
        )
    check_writable(path, protect=(motion.source,))
    if suffix in _NEEDS:
        _require(*_NEEDS[suffix], path)
    return path


def export(
    motion: Motion, keys, path, *, interpolation: str = "linear", target: str = "spec", usd_end_joints: bool = False
) -> dict:
    """Write the key poses of ``motion`` to ``path``, format chosen by the suffix.

    Parameters
    ----------
    motion : Motion
        Skeletal data (any format), or marker data (C3D; glTF only: animated nodes, no skeleton).
        A Z-up skeletal clip (AMASS) is turned to y up first (``meta`` records it); a clip
        whose bones have no lengths (``positions_known`` False) is refused.
    keys : array_like of int, shape (n_keys,)
        File frame indices, sorted, unique, at least two; the export spans ``keys[0] ..
        keys[-1]``.
    path : str or path-like
        ``.glb``, ``.gltf``, ``.usda``, ``.usdc``, ``.usdz`` or ``.fbx``. Written atomically;
        never the file the clip was read from.
    interpolation : {"linear", "cubic"}
        ``"cubic"`` for glTF only (USD time samples and the FBX keys written are linear).
    target : {"spec", "blender"}
        Who plays the file: the played errors are those of slerp (``"spec"``: glTF engines
        and USD; for FBX, whose rotations are Euler curves, the ``euler`` channel rebuild) or
        of nlerp (``"blender"``, its glTF and FBX importers alike) for linear keys. The file is
        the same.
    usd_end_joints : bool
        USD only: also write a leaf joint ``<joint>_end`` per ``End Site``. By default the
        skeleton holds the file's joints only, so an importer makes a bone and an F-curve
        only for what the file has (glTF always has the end nodes: they give the last
        bones their length).

    Returns
    -------
    dict
        JSON-ready: ``export`` (path), ``export_format``, ``interpolation``, ``target``,
        ``played_rebuild`` (``slerp``/``nlerp``/``euler``/``cubic``), ``n_keys``,
        ``stored_floats`` (the key times and the animated values the file holds: ``n_keys x (1 +
        values per key)``, three values per component for cubic; for FBX, whose curves each
        hold their own key times, ``2 x n_keys x curves``), ``span`` (first and last file
        frame), ``duration_s``, and the error of what the target plays against the original
        frames: ``played_position_max_cm``, ``played_position_mean_cm`` (for ``linear``,
        keyposes' slerp-, nlerp- or, for FBX, euler-rebuild errors); for FBX
        ``fbx_vs_slerp_max_cm``, the largest distance between FBX's Euler playback and the
        slerp rebuild; ``warning``: :data:`BLENDER_CUBIC` for cubic keys meant for Blender, else
        absent.

    Raises
    ------
    SettingsError
        Unknown suffix, marker data for USD or FBX, cubic for USD or FBX, bad keys or
        interpolation (exit 2).
    MissingExtraError
        pygltflib or usd-core is not installed (names the extra).
    OutputError
        The target is the input file, or cannot be written (nothing is left behind).
    """
    path = check_export(motion, path, interpolation=interpolation, target=target)
    turned_from = motion.up_axis if motion.skeleton is not None and motion.up_axis != "y" else None
    if turned_from is not None:  # glTF is y up by definition; USD and BVH viewers expect it too
        motion = y_up_motion(motion)
    suffix = path.suffix.lower()
    is_usd = suffix.startswith(".usd")
    poses: KeyPoses | MarkerKeys = marker_keys(motion, keys) if motion.skeleton is None else key_poses(motion, keys)
    meta = _meta(motion, poses.keys, interpolation, target)
    if turned_from is not None:
        meta["turned_to_y_up_from"] = turned_from
    euler: np.ndarray | None = None
    if suffix == ".fbx":
        from keyposes.exporters._fbx import curve_count, euler_played_positions, fbx_bytes

        assert isinstance(poses, KeyPoses)
        meta["written_in"] = "centimetres"
        data = fbx_bytes(motion, poses, meta=meta)
        euler = euler_played_positions(motion, poses)
    elif is_usd:
        from keyposes.exporters._usd import usd_bytes

        data = usd_bytes(poses, suffix=suffix, meta=meta, end_joints=usd_end_joints)  # type: ignore[arg-type]
    else:
        from keyposes.exporters._gltf import gltf_bytes, markers_gltf, skeleton_gltf

        if isinstance(poses, MarkerKeys):
            gltf = markers_gltf(poses, interpolation=interpolation, meta=meta)
        else:
            gltf = skeleton_gltf(poses, interpolation=interpolation, meta=meta)
        data = gltf_bytes(gltf, suffix)
    atomic_write_bytes(path, data, protect=(motion.source,))
    from keyposes.storage import stored_floats

    quaternion = played_positions(poses, interpolation, target=target)
    played = euler if euler is not None and target == "spec" else quaternion
    err = np.linalg.norm(played - _original_cm(poses), axis=-1)
    floats = stored_floats(len(poses.keys), poses.values_per_key, interpolation)
    extra = {}
    if euler is not None:
        slerp = quaternion if target == "spec" else played_positions(poses, interpolation)
        extra = {"fbx_vs_slerp_max_cm": float(np.nanmax(np.linalg.norm(euler - slerp, axis=-1)))}
        floats = 2 * len(poses.keys) * curve_count(motion, poses)  # type: ignore[arg-type]
    fields = {
        "export": str(path),
        "export_format": suffix[1:],
        "interpolation": interpolation,
        "target": target,
        "played_rebuild": "cubic" if interpolation == "cubic" else rebuild_for(target, suffix),
        "n_keys": int(len(poses.keys)),
        "stored_floats": floats,
        "span": [int(poses.keys[0]), int(poses.keys[-1])],
        "duration_s": float(poses.times[-1]),
        "played_position_max_cm": float(np.nanmax(err)),
        "played_position_mean_cm": float(np.nanmean(err)),
        **extra,
    }
    if target == "blender" and interpolation == "cubic":
        fields["warning"] = BLENDER_CUBIC
    return fields
