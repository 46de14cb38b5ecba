"""Export key poses as keys: glTF 2.0 (``.glb``, ``.gltf``) and USD (``.usda``, ``.usdc``, ``.usdz``).

::

    import keyposes
    from keyposes.exporters import export

    motion = keyposes.read("walk.bvh")
    summary = export(motion, [1, 40, 81, 120, 343], "walk_keys.glb")

``keys`` are file frame indices (rows of ``motion.values``, as in the ``keys`` of an
extraction's JSON record); the export covers ``keys[0] .. keys[-1]``, with ``keys[0]`` at
time 0. Only the keys are written: every animated channel has one sample per key and nothing
in between. ``interpolation="linear"`` plays exactly keyposes' slerp rebuild (rotations
slerped, translations lerped), so the centimetre errors keyposes reports are the errors an
engine shows; ``"cubic"`` (glTF only) writes ``CUBICSPLINE`` samplers with tangents fitted by
least squares to the frames between the keys. See ``docs/export.md``.

The optional dependencies (``pip install 'keyposes[export]'``) are imported only here, when a
file is written.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from keyposes.errors import MissingExtraError, SettingsError
from keyposes.exporters._pose import INTERPOLATIONS, KeyPoses, MarkerKeys, key_poses, marker_keys, segments
from keyposes.io._atomic import atomic_write_bytes, check_writable
from keyposes.motion import Motion

__all__ = ["EXPORT_SUFFIXES", "INTERPOLATIONS", "check_export", "export", "played_positions"]

EXPORT_SUFFIXES = (".glb", ".gltf", ".usda", ".usdc", ".usdz")
_NEEDS = {".glb": ("pygltflib", "pygltflib"), ".gltf": ("pygltflib", "pygltflib"),
          ".usda": ("pxr", "usd-core"), ".usdc": ("pxr", "usd-core"), ".usdz": ("pxr", "usd-core")}


def _require(module: str, package: str, path: Path) -> None:
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(f"writing {path.suffix} needs {package}, which is not installed",
                                extra="export") from None


def _meta(motion: Motion, keys: np.ndarray, interpolation: str) -> dict:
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
        "keyposes_version": version(),
    }


def played_positions(poses: KeyPoses | MarkerKeys, interpolation: str = "linear") -> np.ndarray:
    """What an engine plays from the exported keys at every frame of the span, in cm.

    Parameters
    ----------
    poses : KeyPoses or MarkerKeys
        From :func:`keyposes.exporters._pose.key_poses` / ``marker_keys``.
    interpolation : {"linear", "cubic"}
        ``"linear"``: slerp / lerp. ``"cubic"``: glTF ``CUBICSPLINE`` with the fitted tangents,
        rotations normalised after evaluation.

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
        q, t = poses.play_linear()
    return poses.positions_cm(q, t)


def _original_cm(poses: KeyPoses | MarkerKeys) -> np.ndarray:
    if isinstance(poses, MarkerKeys):
        return poses.frame_positions * 100.0
    return poses.positions_cm(poses.frame_rotations, poses.frame_translations)


def check_export(motion: Motion, path, *, interpolation: str = "linear") -> Path:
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
    >>> check_export(kp.read(kp.sample_path()), "walk.fbx")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    keyposes.errors.SettingsError: walk.fbx: unknown export type '.fbx'; expected one of .glb, ...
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
    is_usd = suffix.startswith(".usd")
    if is_usd and motion.skeleton is None:
        raise SettingsError(
            f"{path}: USD export writes a UsdSkel skeleton and this clip has none (marker data): "
            "export it as .glb or .gltf"
        )
    if is_usd and interpolation == "cubic":
        raise SettingsError(
            f"{path}: USD time samples are interpolated linearly only: use --interpolation linear, or a .glb for cubic"
        )
    check_writable(path, protect=(motion.source,))
    _require(*_NEEDS[suffix], path)
    return path


def export(motion: Motion, keys, path, *, interpolation: str = "linear") -> dict:
    """Write the key poses of ``motion`` to ``path``, format chosen by the suffix.

    Parameters
    ----------
    motion : Motion
        Skeletal data (any format), or marker data (C3D; glTF only: animated nodes, no skeleton).
    keys : array_like of int, shape (n_keys,)
        File frame indices, sorted, unique, at least two; the export spans ``keys[0] ..
        keys[-1]``.
    path : str or path-like
        ``.glb``, ``.gltf``, ``.usda``, ``.usdc`` or ``.usdz``. Written atomically; never the
        file the clip was read from.
    interpolation : {"linear", "cubic"}
        ``"cubic"`` for glTF only (USD time samples interpolate linearly).

    Returns
    -------
    dict
        JSON-ready: ``export`` (path), ``export_format``, ``interpolation``, ``n_keys``,
        ``span`` (first and last file frame), ``duration_s``, and the error of what is played
        against the original frames: ``played_position_max_cm``, ``played_position_mean_cm``
        (for ``linear``, keyposes' slerp-rebuild errors).

    Raises
    ------
    SettingsError
        Unknown suffix, marker data for USD, cubic for USD, bad keys or interpolation (exit 2).
    MissingExtraError
        pygltflib or usd-core is not installed (names the extra).
    OutputError
        The target is the input file, or cannot be written (nothing is left behind).
    """
    path = check_export(motion, path, interpolation=interpolation)
    suffix = path.suffix.lower()
    is_usd = suffix.startswith(".usd")
    poses: KeyPoses | MarkerKeys = marker_keys(motion, keys) if motion.skeleton is None else key_poses(motion, keys)
    meta = _meta(motion, poses.keys, interpolation)
    if is_usd:
        from keyposes.exporters._usd import usd_bytes

        data = usd_bytes(poses, suffix=suffix, meta=meta)  # type: ignore[arg-type]
    else:
        from keyposes.exporters._gltf import gltf_bytes, markers_gltf, skeleton_gltf

        if isinstance(poses, MarkerKeys):
            gltf = markers_gltf(poses, interpolation=interpolation, meta=meta)
        else:
            gltf = skeleton_gltf(poses, interpolation=interpolation, meta=meta)
        data = gltf_bytes(gltf, suffix)
    atomic_write_bytes(path, data, protect=(motion.source,))
    err = np.linalg.norm(played_positions(poses, interpolation) - _original_cm(poses), axis=-1)
    return {
        "export": str(path),
        "export_format": suffix[1:],
        "interpolation": interpolation,
        "n_keys": int(len(poses.keys)),
        "span": [int(poses.keys[0]), int(poses.keys[-1])],
        "duration_s": float(poses.times[-1]),
        "played_position_max_cm": float(np.nanmax(err)),
        "played_position_mean_cm": float(np.nanmean(err)),
    }
