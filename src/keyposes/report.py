"""One self-contained HTML report: summary, figures and a skeleton player per clip.

The file fetches nothing: figures are inline base64 PNG, the script and style sheet are
inline, the data sits in ``<script type="application/json">`` blocks, and a
Content-Security-Policy forbids any network access. Every string that came from a file
(paths, joint and method names, settings) is escaped for where it is written: HTML text and
attributes with :func:`html.escape`, JSON inside ``<script>`` with ``<``, ``>`` and ``&`` as
``\\u003c``, ``\\u003e`` and ``\\u0026``.

Inputs are :class:`keyposes.result.Extraction` and :class:`keyposes.comparison.Comparison`
values; rows come from :meth:`keyposes.result.Result.row`, body geometry from
:mod:`keyposes.body`, the player's data from :mod:`keyposes.player` (numbers only). One module
(most of it the HTML shell and its escaping) so that every place a string from a file is
written is in one file to audit.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from keyposes.clip import NO_POSITIONS
from keyposes.comparison import Comparison
from keyposes.errors import MissingExtraError
from keyposes.io._atomic import atomic_write_text
from keyposes.player import MAX_PLAYER_FRAMES, player_data
from keyposes.report_figures import P99_DEFINITION, clip_figures, dataset_figures
from keyposes.result import Extraction

__all__ = ["render_report", "write_report", "ordinal", "DEFAULT_PRIMARY", "MAX_PLAYER_FRAMES", "P99_DEFINITION"]

DEFAULT_PRIMARY = ("curves:tsne", "curves")
"""Which result of a comparison the summary, figures and player show, in order of preference."""


def ordinal(n: int) -> str:
    """``1st``, ``2nd``, ``3rd``, ``4th``, ``11th``, ``22nd``.

    Examples
    --------
    >>> [ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 103)]
    ['1st', '2nd', '3rd', '4th', '11th', '12th', '13th', '21st', '22nd', '103rd']
    """
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


CSP = (
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline'; base-uri 'none'; form-action 'none'"
)


# --------------------------------------------------------------------------- escaping


def _h(value) -> str:
    """Escape for HTML text and double- or single-quoted attributes."""
    return html.escape("" if value is None else str(value), quote=True)


def script_json(obj) -> str:
    """JSON safe to place inside a ``<script>`` element.

    ``<``, ``>``, ``&`` and the JavaScript line separators are written as ``\\uXXXX``
    escapes, so no string in the data can close the element or open a comment;
    ``JSON.parse`` reads them back unchanged. Non-finite floats become ``null``.
    """
    text = json.dumps(_finite(obj), ensure_ascii=True, separators=(",", ":"), allow_nan=False)
    return (
        text.replace("<", "\\u003c")
        .replace(">", "\\u003e")
        .replace("&", "\\u0026")
        .replace("\u2028", "\\u2028")
        .replace("\u2029", "\\u2029")
    )


def _finite(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


# --------------------------------------------------------------------------- inputs


def _file_name(obj) -> str:
    return Path(str(getattr(obj, "source", None) or "clip")).name


def _method_key(ex: Extraction) -> str:
    return ex.key_name


class _Clip:
    """One clip of the report: its primary extraction and, if any, its comparison."""

    def __init__(self, item, primary):
        self.comparison: Comparison | None
        if isinstance(item, Comparison):
            self.comparison = item
            results = dict(item.results)
            if not results:
                raise ValueError(f"comparison of {_file_name(item)!r} has no results")
            name = next((p for p in primary if p in results), None)
            if name is None:
                name = next((m for m in results if m.split(":")[0] in primary), next(iter(results)))
            self.primary_name = name
            self.ex = results[name]
            self.results = results
        else:
            self.comparison = None
            self.ex = item
            self.primary_name = _method_key(item)
            self.results = {self.primary_name: item}
        self.name = _file_name(self.ex)
        self.source = str(getattr(self.ex, "source", "") or "")

    def errors(self, ex=None):
        ex = self.ex if ex is None else ex
        return ex.result.errors.to_json()


def _row(clip: _Clip, ex: Extraction, name: str) -> dict:
    """The result's row, with the report's clip and method names."""
    row = ex.result.row()
    return {**row, "clip": clip.name, "method": name, "ratio_pct": 100.0 * row["compression_ratio"]}


def _distances(ex: Extraction) -> np.ndarray:
    """Distance of every joint in every frame of ``ex``, cm, flattened (the p99's population)."""
    d = np.linalg.norm(np.asarray(ex.rebuilt_positions, dtype=float) - np.asarray(ex.positions, dtype=float), axis=-1)
    return d.reshape(-1)


def _sort_key_worst(row):
    v = row["position_max_cm"] if row["position_max_cm"] is not None else row["mae"]
    v = float("-inf") if v is None or not math.isfinite(float(v)) else float(v)
    return -v


def _num(v, fmt="{:.3g}") -> str:
    if v is None:
        return "-"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _h(v)
    if not math.isfinite(f):
        return "-"
    return _h(fmt.format(f))


# --------------------------------------------------------------------------- figures


def _figure_html(title, caption, uri):
    return (
        f'<figure><img src="{uri}" alt="{_h(title)}" loading="eager">'
        f"<figcaption><strong>{_h(title)}.</strong> {_h(caption)}</figcaption></figure>"
    )


# --------------------------------------------------------------------------- sections


#: The error and time columns every table of the report ends with (key of the row, header, format).
_ERROR_COLS = (
    ("position_mean_cm", "pos. mean (cm)", "{:.3g}"),
    ("position_p99_cm", "pos. p99 (cm)", "{:.3g}"),
    ("position_max_cm", "pos. max (cm)", "{:.3g}"),
    ("position_max_frame", "worst frame", "{:.0f}"),
    ("position_max_joint", "worst joint", None),
    ("skate_cm", "skate (cm/frame)", "{:.3g}"),
    ("stance_drift_max_cm", "stance drift (cm)", "{:.3g}"),
    ("skating_ratio", "skating ratio", "{:.3f}"),
    ("skating_ratio_original", "skating ratio, original", "{:.3f}"),
    ("seconds", "time (s)", "{:.2f}"),
)

_SUMMARY_COLS = (
    ("clip", "clip", None),
    ("method", "method", None),
    ("n_frames_used", "frames", "{:.0f}"),
    ("n_keys", "keys", "{:.0f}"),
    ("stored_floats", "stored floats", "{:.0f}"),
    ("ratio_pct", "ratio (%)", "{:.2f}"),
    ("mae", "MAE", "{:.4g}"),
    *_ERROR_COLS,
)


def _table(rows, cols, *, link=None, mark=None):
    head = "".join(f'<th class="{"num" if fmt else ""}" scope="col">{_h(label)}</th>' for _, label, fmt in cols)
    body = []
    for i, row in enumerate(rows):
        cls = mark(i, row) if mark else ""
        cells = []
        for key, _, fmt in cols:
            v = row.get(key)
            if fmt:
                cells.append(f'<td class="num">{_num(v, fmt)}</td>')
            elif key == "clip" and link:
                cells.append(f'<td><a href="#{_h(link(row))}">{_h(v)}</a></td>')
            else:
                cells.append(f"<td>{_h(v) if v is not None else '-'}</td>")
        body.append(f'<tr class="{cls}" data-clip="{_h(row["clip"])}">' + "".join(cells) + "</tr>")
    return f'<div class="table-wrap"><table><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></div>'


def _summary_section(clips, ids):
    rows = sorted((_row(c, c.ex, c.primary_name) for c in clips), key=_sort_key_worst)
    link = {c.name: ids[i] for i, c in enumerate(clips)}
    table = _table(
        rows,
        _SUMMARY_COLS,
        link=lambda r: link.get(r["clip"], ""),
        mark=lambda i, r: "worst summary-row" if i == 0 and len(rows) > 1 else "summary-row",
    )
    n_frames = sum(r["n_frames_used"] for r in rows)
    n_keys = sum(r["n_keys"] for r in rows)
    # every joint in every frame of every clip: the tables' definition of p99, over the data set
    pe = np.concatenate([_distances(c.ex) for c in clips]) if clips else np.zeros(0)
    ce = np.concatenate([np.asarray(c.ex.channel_error, dtype=float) for c in clips]) if clips else np.zeros(0)
    worst = rows[0] if rows else None
    total = ""
    if pe.size and worst is not None:
        total = (
            f'<p class="dataset">Over all {len(rows)} clip(s): {n_frames} frames, {n_keys} keys '
            f"({100.0 * n_keys / max(1, n_frames):.2f}%), MAE {_num(np.nanmean(ce), '{:.4g}')}; position error over "
            f"every joint in every frame: median {_num(np.nanmedian(pe))} cm, p99 {_num(np.nanpercentile(pe, 99))} cm. "
            f"Worst single joint error {_num(worst['position_max_cm'])} cm in {_h(worst['clip'])} "
            f"at frame {_num(worst['position_max_frame'], '{:.0f}')}"
            f" ({_h(worst['position_max_joint'])}).</p>"
        )
    explain = (
        '<p class="muted">Clips are sorted worst first by their largest joint position error. '
        "<strong>MAE</strong>: the paper's mean absolute difference over all frames and channels between the clip "
        "and the clip rebuilt by linear interpolation between the keys (degrees for rotations, file units for the "
        "root translation). <strong>pos.</strong>: distance between original and rebuilt joint (C3D: marker) "
        "positions, in centimetres, the positions rebuilt as <code>--rebuild</code> says (default: slerp of the "
        "joint rotations); mean, p99 and max are taken over every joint in every frame used (p99: the 99th "
        "percentile of those distances), with the frame (file numbering) and joint of the max.</p>"
    )
    return f'<section id="summary"><h2>Summary</h2>{explain}{table}{total}</section>'


_METHOD_COLS = (
    ("method", "method", None),
    ("n_keys", "keys", "{:.0f}"),
    ("stored_floats", "stored floats", "{:.0f}"),
    ("ratio_pct", "ratio (%)", "{:.2f}"),
    ("mae", "MAE", "{:.4g}"),
    ("rmse", "RMSE", "{:.4g}"),
    *_ERROR_COLS,
)


def _player_html(pid, json_id, ex):
    n_keys = len(ex.keys)
    return f"""
<div class="kp-player" id="{pid}" data-json="{json_id}" tabindex="0">
  <canvas class="kp-canvas" width="960" height="420" role="img"
    aria-label="skeleton player: original (dark) and rebuilt (orange) poses"></canvas>
  <div class="kp-controls">
    <button type="button" class="kp-play">Play</button>
    <input type="range" class="kp-slider" min="0" max="0" value="0" step="1" aria-label="frame">
    <span class="kp-readout">frame <output class="kp-frame">-</output> &middot;
      <output class="kp-time">0.00</output> s</span>
    <label>speed <select class="kp-speed"><option value="0.25">0.25&times;</option>
      <option value="0.5">0.5&times;</option>
      <option value="1" selected>1&times;</option><option value="2">2&times;</option></select></label>
    <label><input type="checkbox" class="kp-show-orig" checked>
      <span class="legend-swatch" style="background:#333"></span>original</label>
    <label><input type="checkbox" class="kp-show-rebuilt" checked>
      <span class="legend-swatch" style="background:#ff7f0e"></span>rebuilt</label>
  </div>
  <div class="kp-timeline" title="position error over time; red marks are the {n_keys} key frames (click one to jump)">
    <canvas class="kp-errcanvas"></canvas><div class="kp-cursor"></div>
  </div>
  <div class="kp-contacts" aria-label="foot contacts of the original, under the key marks"></div>
  <div class="kp-status"><span class="kp-keyflag">-</span> &middot; mean joint position error
    <output class="kp-poserr">-</output> cm &middot; mean channel error <output class="kp-chanerr">-</output>
    &middot; worst joint <output class="kp-worst">-</output></div>
</div>"""


def _clip_section(i, clip, sid, *, figures, max_player_frames, max_poses):
    ex = clip.ex
    parts = [f'<section class="clip" id="{sid}"><h2>{_h(clip.name)}</h2>']
    n = int(np.asarray(ex.position_error).shape[0])
    parts.append(
        f'<p class="meta">source <code>{_h(clip.source)}</code> &middot; {_h(f"{float(ex.fps):g}")} fps'
        f" &middot; {n} frames used, file frames {int(ex.start)}-{int(ex.start) + n - 1}"
        f" &middot; shown: <strong>{_h(clip.primary_name)}</strong>, {len(ex.keys)} keys</p>"
    )
    if clip.comparison is not None:
        rows = [_row(clip, r, name) for name, r in clip.results.items()]

        def by_mae(r):
            return float("inf") if r["mae"] is None or not math.isfinite(float(r["mae"])) else float(r["mae"])

        rows.sort(key=by_mae)
        parts.append("<h3>Methods at the same budget</h3>")
        parts.append(_table(rows, _METHOD_COLS, mark=lambda j, r: "best" if j == 0 else ""))
        parts.append(
            f'<p class="muted">Sorted by MAE, best first. {_h(P99_DEFINITION)}; max over the same, '
            "with its frame (file numbering).</p>"
        )
    if not ex.clip.positions_known:  # no bone lengths (AMASS without a body model): no player, no poses
        parts.append(
            f'<p class="muted no-positions">{_h(NO_POSITIONS)}: the player and the key poses figure '
            "are left out, and the position columns are blank.</p>"
        )
        if figures:
            parts.append("<h3>Figures</h3>")
            parts.extend(_figure_html(*f) for f in clip_figures(clip, max_poses=max_poses))
        parts.append("</section>")
        return "\n".join(parts)
    data = player_data(ex, max_frames=max_player_frames)
    json_id = f"kp-data-{i}"
    parts.append("<h3>Player</h3>")
    step = int(data["step"])
    note = (
        f" Subsampled for the player to every {ordinal(step)} frame plus every key frame "
        f"({len(data['frames'])} of {len(ex.position_error)} frames), so the arrow keys step {step} frames "
        "(less next to a key); the figures and tables use all frames."
        if step > 1
        else " The arrow keys step one frame."
    )
    parts.append(
        '<p class="muted">Original (dark) and rebuilt from the keys (orange), overlaid, camera following the root. '
        "Click a red mark on the timeline to jump to that key frame. Under it, one lane per foot joint: the "
        "frames the original has it planted (docs/contacts.md), then the jump apexes and the holds." + _h(note) + "</p>"
    )
    parts.append(_player_html(f"player-{i}", json_id, ex))
    parts.append(f'<script type="application/json" id="{json_id}">{script_json(data)}</script>')
    if figures:
        parts.append("<h3>Figures</h3>")
        parts.extend(_figure_html(*f) for f in clip_figures(clip, max_poses=max_poses))
    parts.append("</section>")
    return "\n".join(parts)


def _kv(mapping):
    items = []
    for k, v in (mapping or {}).items():
        text = v if isinstance(v, str) else json.dumps(_finite(v), sort_keys=True, default=str)
        items.append(f"<dt>{_h(k)}</dt><dd>{_h(text)}</dd>")
    return f'<dl class="kv">{"".join(items)}</dl>' if items else '<p class="muted">none given</p>'


def _asset(name: str) -> str:
    return resources.files("keyposes").joinpath("report_assets", name).read_text(encoding="utf-8")


# --------------------------------------------------------------------------- public


def render_report(
    items,
    *,
    settings: dict,
    versions: dict,
    title="keyposes report",
    figures=True,
    max_player_frames=MAX_PLAYER_FRAMES,
    primary=DEFAULT_PRIMARY,
    generated=None,
    max_poses: int | None = None,
) -> str:
    """The whole report as one HTML string.

    Parameters
    ----------
    items : comparison or extraction, or a list of them
        One clip each. For a comparison, the summary, player and figures show the result
        named first in ``primary`` that it holds (else its first result), and a table
        compares all its methods.
    settings : dict
        What produced the results (command line options, parameters); shown verbatim.
    versions : dict
        Package versions (keyposes, numpy, openTSNE, ...); shown verbatim.
    title : str
    figures : bool
        Draw the figures (matplotlib, a core dependency). Without matplotlib a
        :class:`~keyposes.errors.MissingExtraError` is raised before anything is drawn:
        figures are never left out silently; ``figures=False`` leaves them out on purpose
        (and the report says so).
    max_player_frames : int
        Longer clips are subsampled for the player only (keys always kept).
    primary : sequence of str
        Method names (or prefixes before ``:``) to show first, in order of preference.
    max_poses : int, optional
        The key poses figure draws at most this many keys, spread evenly over the clip
        (default :data:`keyposes.plot.MAX_POSES`).
    generated : str, optional
        Timestamp text; default: now, UTC.

    Returns
    -------
    str
        The HTML document. It loads nothing from the network.
    """
    if not isinstance(items, (list, tuple)):
        items = [items]
    if not items:
        raise ValueError("nothing to report: give at least one extraction or comparison")
    clips = [_Clip(item, tuple(primary)) for item in items]
    # Sections in the summary's order: worst clip first.
    order = sorted(range(len(clips)), key=lambda i: _sort_key_worst(_row(clips[i], clips[i].ex, clips[i].primary_name)))
    clips = [clips[i] for i in order]
    ids = [f"clip-{i}" for i in range(len(clips))]
    figure_note = "" if figures else '<p class="muted">Figures left out, as asked (figures=False).</p>'
    if figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise MissingExtraError("the report's figures need matplotlib", extra="plot") from None
    if max_poses is None:
        from keyposes.plot.poses import MAX_POSES as max_poses
    elif max_poses < 1:
        raise ValueError(f"max_poses must be 1 or more, got {max_poses}")
    generated = generated or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    toc = " ".join(f'<a href="#{sid}">{_h(c.name)}</a>' for sid, c in zip(ids, clips, strict=False))
    body = [
        f'<header><h1>{_h(title)}</h1><p class="meta">{len(clips)} clip(s) &middot; generated {_h(generated)}'
        f" &middot; keyposes {_h((versions or {}).get('keyposes', '?'))}</p>"
        f'<nav class="toc">clips: {toc} <a href="#settings">settings and versions</a></nav></header>',
        _summary_section(clips, ids),
        figure_note,
    ]
    if figures:
        body.append('<section id="dataset-figures"><h2>All clips</h2>')
        body.extend(_figure_html(*f) for f in dataset_figures(clips))
        body.append("</section>")
    for i, (clip, sid) in enumerate(zip(clips, ids, strict=False)):
        body.append(
            _clip_section(i, clip, sid, figures=figures, max_player_frames=max_player_frames, max_poses=max_poses)
        )
    body.append(f'<section id="settings"><h2>Settings</h2>{_kv(settings)}<h2>Versions</h2>{_kv(versions)}</section>')
    if any("cmu" in c.source.lower() for c in clips):
        body.append(
            '<footer><p class="muted">CMU clips: "The data used in this project was obtained from '
            'mocap.cs.cmu.edu. The database was created with funding from NSF EIA-0196217."</p></footer>'
        )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{_h(title)}</title>\n<style>\n{_asset('report.css')}\n</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + f"\n<script>\n{_asset('player.js')}\n</script>\n</body>\n</html>\n"
    )


def write_report(items, path, *, settings: dict, versions: dict, **options) -> Path:
    """Render the report and write it atomically (temporary file beside ``path``, then rename).

    Parameters
    ----------
    items : comparison or extraction, or a list of them
    path : str or Path
        Where to write; should end in ``.html``.
    settings, versions : dict
    **options
        Passed to :func:`render_report`.

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"a report is HTML: {path.name!r} should end in .html")
    text = render_report(items, settings=settings, versions=versions, **options)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)
    return path
