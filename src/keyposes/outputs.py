"""What the library writes and prints: records as JSON, the tables, an extraction's files.

The CLI only chooses which of these to call; the texts and file names are made here, from
:meth:`keyposes.result.Result.row` and the column tuples of :mod:`keyposes.result`.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from keyposes.clip import NO_POSITIONS
from keyposes.comparison import Comparison
from keyposes.errors import OutputError, SettingsError
from keyposes.io._atomic import atomic_write_text, same_file
from keyposes.io.bvh import format_bvh
from keyposes.motion import Motion
from keyposes.reconstruction import reconstruct
from keyposes.result import TABLE_COLUMNS, Extraction, Result

__all__ = [
    "OUTPUT_SUFFIXES",
    "NotFiniteWarning",
    "comparison_csv",
    "comparison_table",
    "dumps",
    "extraction_outputs",
    "info_line",
    "is_output",
    "json_ready",
    "keys_line",
    "numbering_note",
    "point_word",
    "summary_line",
    "write_extraction",
]

PathLike = str | os.PathLike[str]

#: The endings of the files keyposes writes beside a clip's name (never read back as clips).
OUTPUT_SUFFIXES = (".keys.json", ".rebuilt.bvh")


def is_output(path: PathLike) -> bool:
    """Whether ``path`` is named like one of keyposes' own outputs (``*.rebuilt.bvh``, ...)."""
    return Path(path).name.lower().endswith(OUTPUT_SUFFIXES)


def point_word(fmt: str, *, plural: bool = True) -> str:
    """``"joints"`` for skeletal clips, ``"markers"`` for marker data (C3D)."""
    word = "marker" if fmt == "c3d" else "joint"
    return word + "s" if plural else word


def numbering_note(fmt: str, meta: Mapping[str, Any] | None = None) -> str:
    """What the frame numbers keyposes prints count: file frames from 0, and for ASF/AMC how
    they relate to the .amc's own frame labels."""
    first = (meta or {}).get("amc_first_frame")
    if fmt == "asfamc" and first is not None:
        return f"file numbering from 0; the .amc labels frame 0 as {first}, so add {first} for its labels"
    return "file numbering: frame 0 is the file's first frame"


def keys_line(r: Result, meta: Mapping[str, Any] | None = None) -> str:
    """The key frames of ``r`` on one line, saying which numbering they are in.

    Examples
    --------
    >>> import keyposes as kp
    >>> r = kp.extract(kp.read(kp.sample_path()), kp.Settings(method="uniform", budget=kp.Budget(n_keys=3))).result
    >>> keys_line(r)
    "key frames (file numbering: frame 0 is the file's first frame): 1 172 343"
    """
    return f"key frames ({numbering_note(r.format, meta)}): {' '.join(map(str, r.keys))}"


class NotFiniteWarning(UserWarning):
    """A record held numbers that are not finite (an infinite rate, a NaN error): written as JSON null."""


def json_ready(obj: Any, where: str = "") -> tuple[Any, list[str]]:
    """``obj`` with NumPy scalars and arrays as Python numbers and lists, mappings as dicts,
    tuples as lists, and every non-finite float as ``None``; and the dotted keys of those
    (``errors.mae``, ``clips[0].fps``), so that the caller can say which were nulled."""
    nulled: list[str] = []

    def walk(o: Any, at: str) -> Any:
        if isinstance(o, np.generic):
            o = o.item()
        elif isinstance(o, np.ndarray):
            o = o.tolist()
        if isinstance(o, float):
            if math.isfinite(o):
                return o
            nulled.append(at or "(the value)")
            return None
        if isinstance(o, Mapping):
            return {k: walk(v, f"{at}.{k}" if at else str(k)) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [walk(v, f"{at}[{i}]") for i, v in enumerate(o)]
        return o

    return walk(obj, where), nulled


def dumps(obj: Any) -> str:
    """``obj`` as indented JSON, NumPy scalars and arrays as numbers and lists.

    JSON has no infinities or NaN: a non-finite number is written as ``null`` and a
    :class:`NotFiniteWarning` names it (one line), never a ``ValueError`` mid-output.
    """
    ready, nulled = json_ready(obj)
    if nulled:
        shown = ", ".join(nulled[:5]) + (f" and {len(nulled) - 5} more" if len(nulled) > 5 else "")
        warnings.warn(
            f"{len(nulled)} number{'s' if len(nulled) != 1 else ''} not finite, written as null: {shown}",
            NotFiniteWarning,
            stacklevel=2,
        )
    return json.dumps(ready, indent=2, allow_nan=False)


def info_line(s: Mapping[str, Any]) -> str:
    """One line about a clip from :meth:`keyposes.motion.Motion.summary`."""
    ref = "none" if s["reference_frame"] is None else f"frame {s['reference_frame']}"
    first = s["meta"].get("amc_first_frame") if s.get("meta") else None
    if first is not None:
        ref += f"; frames numbered from 0 (the .amc labels its first frame {first})"
    if s["n_joints"] is not None:
        orders = "/".join(s["rotation_orders"]) or "-"
        what = f"{s['n_joints']} joints, {s['n_channels']} channels, rotation orders {orders}"
        layout = s["meta"].get("layout") if s.get("meta") else None
        if layout is not None:  # AMASS: the body family, where the bone lengths come from, Z up
            bones = (
                f"bone lengths from {s['meta']['body_model']}"
                if s["meta"].get("body_model")
                else "no body model given: no bone lengths"
            )
            gender = f"{s['meta']['gender']}, " if s["meta"].get("gender") else ""
            what += f" ({layout}, {gender}{bones}, {s['meta'].get('up_axis', 'y')} up)"
    else:
        gaps = s["meta"].get("gaps")
        what = f"{s['n_markers']} markers" + (f" ({sum(gaps.values())} samples missing)" if gaps else "")
    frames = f" (file frames {s['frames'][0]}-{s['frames'][1]})" if s.get("frames") else ""
    return (
        f"{s['path']}: {s['format']}, {s['n_frames']} frames{frames} at {s['fps']:.6g} fps "
        f"({s['duration_s']:.2f} s), {what}; unit {s['length_unit']} "
        f"({s['cm_per_unit']:.4g} cm{_unit_evidence(s['meta'].get('length_unit_detection'))}); reference pose: {ref}"
        + _fbx_facts(s["meta"])
    )


def _fbx_facts(meta: Mapping[str, Any]) -> str:
    """The take read and every take of an FBX file, its version, writer and axes, for :func:`info_line`."""
    takes = meta.get("takes") if meta else None
    if not takes or "fbx_version" not in meta:
        return ""
    listed = ", ".join(f"{t['name']!r} ({t['frames']} frame{'s' if t['frames'] != 1 else ''})" for t in takes)
    version = meta["fbx_version"]
    creator = f" by {meta['creator']}" if meta.get("creator") else ""
    return (
        f"; take {meta['take']!r} (takes: {listed}); FBX {version // 1000}.{version % 1000 // 100}"
        f"{' binary' if meta.get('binary') else ' ASCII'}{creator}, {meta['axes']}"
    )


def _unit_evidence(d: Mapping[str, Any] | None) -> str:
    """How the length unit was found, for :func:`info_line` (units.detect_length_unit's record)."""
    if not d or d.get("source") != "detected":
        return "" if not d else f", {d.get('source', 'given')}"
    if d.get("height_cm") is None:
        return f", {d.get('confidence', 'no')} confidence"
    return (
        f", detected from a {d['extent']:.3g}-unit rest pose: {d['height_cm']:.0f} cm tall, "
        f"{d['confidence']} confidence, margin {d['margin']:.2f}x"
    )


def summary_line(r: Result) -> str:
    """One line about an extraction: keys, method, every error with its place, run time."""
    e = r.errors
    emb = f" on {r.embedding}" if r.embedding else ""
    floats = "" if r.stored_floats is None else f", {r.stored_floats} floats stored"
    cubic = " cubic" if r.interpolation == "cubic" else ""
    return (
        f"{r.source}: {r.n_keys}{cubic} keys of {r.n_frames_used} frames "
        f"({100 * r.compression_ratio:.2f} %{floats}), {r.method}{emb}; "
        f"MAE {e.mae:.4g}, RMSE {e.rmse:.4g}, max {e.max_abs:.4g} ({e.max_abs_channel} at frame {e.max_abs_frame}); "
        + (
            f"{point_word(r.format)} {e.position_mean_cm:.3g} cm mean, {e.position_p99_cm:.3g} cm p99, "
            f"{e.position_max_cm:.3g} cm max ({e.position_max_joint} at frame {e.position_max_frame}); "
            if e.positions_known
            else f"{NO_POSITIONS}; "
        )
        + f"{skate_text(e)}{r.seconds:.2f} s"
    )


def _opt(v: float | None, fmt: str, none: str = "-") -> str:
    return none if v is None else format(v, fmt)


def skate_text(e: Any) -> str:
    """The feet of an :class:`~keyposes.result.Errors`, for :func:`summary_line` ("" without feet)."""
    if e.skating_ratio_original is None:
        return ""
    return (
        f"feet: skate {_opt(e.skate_cm, '.3g')} cm/frame, stance drift {_opt(e.stance_drift_max_cm, '.3g')} cm "
        f"max, skating ratio {e.skating_ratio:.3f} (original {e.skating_ratio_original:.3f}); "
    )


def _cm(value: float | None) -> str:
    """A cm column of the comparison table; ``-`` where the positions are not known."""
    return f"{'-':>9}" if value is None else f"{value:>9.3f}"


def comparison_table(comparisons: Sequence[Comparison]) -> str:
    """The paper's Tables 1 and 2 for the clips compared, as aligned text."""
    lines = []
    for c in comparisons:
        first, last = c.frames_used
        lines.append(f"{c.source}: {last - first + 1} frames used (file frames {first}-{last})")
        lines.append(
            f"  {'method':<16}{'keys':>6}{'floats':>9}{'ratio %':>9}{'MAE':>10}{'RMSE':>10}{'max':>10}"
            f"{'mean cm':>9}{'p99 cm':>9}{'max cm':>9}{'skate':>7}{'drift':>7}{'skating':>8}{'s':>8}"
        )
        for name, ex in c.results.items():
            r = ex.result.row()
            lines.append(
                f"  {name:<16}{r['n_keys']:>6}{r['stored_floats'] or '':>9}{100 * r['compression_ratio']:>9.2f}"
                f"{r['mae']:>10.4f}{r['rmse']:>10.4f}"
                f"{r['max_abs']:>10.3f}{_cm(r['position_mean_cm'])}{_cm(r['position_p99_cm'])}"
                f"{_cm(r['position_max_cm'])}{_opt(r['skate_cm'], '.3f'):>7}{_opt(r['stance_drift_max_cm'], '.2f'):>7}"
                f"{_opt(r['skating_ratio'], '.3f'):>8}{r['seconds']:>8.2f}"
            )
        first_row = next(iter(c.results.values()), None)
        if first_row is not None and first_row.result.errors.skating_ratio_original is not None:
            lines.append(
                f"  {'original':<16}{'':>6}{'':>9}{'':>9}{'':>10}{'':>10}{'':>10}{'':>9}{'':>9}{'':>9}{'':>7}"
                f"{'':>7}{first_row.result.errors.skating_ratio_original:>8.3f}"
            )
        lines.append("")
    lines.append(
        "MAE, RMSE, max: the paper's channel errors (degrees and file units) of the linear rebuild; "
        "cm: joint (marker) position errors of the --rebuild rebuild (default slerp) over every joint in every "
        "frame: their mean, 99th percentile and largest. Feet (docs/contacts.md): skate, the rebuilt foot joints' "
        "mean horizontal slide per frame where the original is in contact (cm, PhysDiff's); drift, the largest "
        "distance from the original's planted foot joint (cm); skating, GMD's skating ratio ('-': no feet)."
    )
    if any(not ex.result.errors.positions_known for c in comparisons for ex in c.results.values()):
        lines.append(f"cm '-': {NO_POSITIONS}.")
    lines.append(
        "'optimal' minimises the total squared channel error of the linear rebuild at this count, so no row has a "
        "smaller RMSE; its MAE need not be the smallest."
    )
    return "\n".join(lines)


def _csv(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def comparison_csv(comparisons: Sequence[Comparison]) -> str:
    """One CSV row per clip and method: source, method, then :data:`~keyposes.result.TABLE_COLUMNS`."""
    rows = []
    for c in comparisons:
        for name, ex in c.results.items():
            r = ex.result.row()
            rows.append([c.source, name, *[r[k] for k in TABLE_COLUMNS]])
    return _csv(["source", "method", *TABLE_COLUMNS], rows)


def extraction_outputs(source: PathLike, out_dir: PathLike, *, bvh: bool = False) -> list[Path]:
    """The files :func:`write_extraction` writes for the clip read from ``source``:
    ``<stem>.keys.json`` and, with ``bvh``, ``<stem>.rebuilt.bvh``. Refuses (``SettingsError``)
    a target that is the input itself, so that this can be checked before any work.

    Refuses (``OutputError``) to overwrite the outputs of another clip of the same name
    (``a/11_01.bvh`` then ``b/11_01.amc`` into one folder): an existing ``.keys.json`` is
    replaced only when it records the same source file (the same run again)."""
    stem = Path(source).stem
    outputs = [Path(out_dir) / f"{stem}.keys.json"]
    if bvh:
        outputs.append(Path(out_dir) / f"{stem}.rebuilt.bvh")
    for out in outputs:
        if same_file(out, source):
            raise SettingsError(f"{out}: is the input file; choose another --out folder")
    record = outputs[0]
    if record.exists():
        try:
            before = json.loads(record.read_text(encoding="utf-8")).get("source")
        except (OSError, ValueError, AttributeError):
            before = None
        if before is None or not _same_path(before, source):
            what = f"the keys of {before}" if before else "a file keyposes did not write"
            raise OutputError(
                f"holds {what}; not overwritten with those of {source} (choose another --out folder, or remove it)",
                path=str(record),
            )
    return outputs


def _same_path(a: PathLike, b: PathLike) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def write_extraction(ex: Extraction, motion: Motion, outputs: Sequence[PathLike]) -> list[Path]:
    """Write the record (and the rebuilt clip as BVH) of ``ex`` to ``outputs`` (from
    :func:`extraction_outputs`): everything is computed first, then each file is written
    atomically, never over ``motion.source``.

    The rebuilt BVH lines up with the original frame for frame: it has the file's number of
    frames, the frames used rebuilt from the keys, and every frame outside them (the
    reference T-pose frame left out, frames outside ``--frames``) copied as it was, so frame
    ``k`` of one is frame ``k`` of the other and the keys of ``.keys.json`` index both."""
    texts: dict[Path, str] = {Path(outputs[0]): dumps(ex.result.to_json()) + "\n"}
    if len(outputs) > 1:
        texts[Path(outputs[1])] = format_bvh(rebuilt_motion(ex, motion))
    protect = [motion.source] if motion.source else []
    for out, text in texts.items():
        atomic_write_text(out, text, protect=protect)
    return list(texts)


def rebuilt_motion(ex: Extraction, motion: Motion) -> Motion:
    """``motion`` with the frames ``ex`` used rebuilt from its keys, every other frame as it was.

    Examples
    --------
    >>> import keyposes as kp
    >>> m = kp.read(kp.sample_path())
    >>> ex = kp.extract(m, kp.Settings(method="uniform", budget=kp.Budget(n_keys=5)))
    >>> r = rebuilt_motion(ex, m)
    >>> r.n_frames == m.n_frames, bool((r.values[0] == m.values[0]).all()), bool((r.values[87] == m.values[87]).all())
    (True, True, True)
    """
    if motion.skeleton is None:
        raise SettingsError(f"{motion.source}: marker data has no skeleton: --bvh needs a skeletal clip")
    first, last = ex.result.frames_used
    rebuilt = reconstruct(motion.frames(first, last + 1), ex.key_rows, mode=ex.result.settings.rebuild)
    values = np.array(motion.values, copy=True)
    values[first : last + 1] = rebuilt.values
    return motion.replace(values=values)
