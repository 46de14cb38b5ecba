"""keyposes.report: one self-contained HTML file, escaped, worst clip first."""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from keyposes import report

from builders import (
    HOSTILE,
    HOSTILE_SOURCE,
    hostile_joints,
    make_extraction,
    synthetic_comparison,
    synthetic_extraction,
)

SETTINGS = {"n_keys": None, "embedding": "tsne", "note": "<b>bold?</b>"}
VERSIONS = {"keyposes": "0.1.0", "numpy": np.__version__}


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.attrs, self.scripts, self.tags = [], [], []
        self._in_script = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs.extend((tag, k, v) for k, v in attrs)
        if tag == "script":
            self._in_script = dict(attrs)
            self.scripts.append([dict(attrs), ""])

    def handle_endtag(self, tag):
        if tag == "script":
            self._in_script = None

    def handle_data(self, data):
        if self._in_script is not None:
            self.scripts[-1][1] += data


def parse(html_text):
    p = _Collect()
    p.feed(html_text)
    return p


@pytest.fixture(scope="module")
def clips():
    """Three clips of different badness; the hostile one is the worst."""
    return [
        synthetic_comparison(source="a/calm_walk.bvh", scale=0.5),
        synthetic_comparison(source=HOSTILE_SOURCE, joint_names=hostile_joints(), scale=3.0),
        synthetic_comparison(n_frames=180, source="c/medium.bvh", scale=1.5),
    ]


@pytest.fixture(scope="module")
def page(clips):
    return report.render_report(clips, settings=SETTINGS, versions=VERSIONS, figures=False, generated="test")


def test_fetches_nothing(page):
    assert not re.search(r"https?://", page, re.I)
    doc = parse(page)
    for tag, attr, value in doc.attrs:
        if attr in ("src", "href", "action", "poster", "srcset", "data"):
            assert value.startswith(("#", "data:")), (tag, attr, value)
    assert "link" not in doc.tags and "iframe" not in doc.tags
    assert all("src" not in attrs for attrs, _ in doc.scripts)
    assert "default-src 'none'" in page  # the CSP forbids fetches even if something slipped in


def test_hostile_names_are_escaped_everywhere(page, clips):
    assert HOSTILE not in page
    assert "window.__pwned=2" not in page.replace("window.__pwned=2&quot;", "")  # only ever as escaped text
    assert "<img" not in page
    assert "&lt;script&gt;window.__pwned=1&lt;/script&gt;" in page  # shown, as text
    doc = parse(page)
    # Exactly the player script plus one JSON block per clip: no injected script element.
    kinds = sorted(attrs.get("type", "js") for attrs, _ in doc.scripts)
    assert kinds == ["application/json"] * len(clips) + ["js"]
    for attrs, text in doc.scripts:
        if attrs.get("type") == "application/json":
            assert "<" not in text and ">" not in text and "&" not in text
    # The JSON reads back to the exact names.
    data = [json.loads(text) for attrs, text in doc.scripts if attrs.get("type") == "application/json"]
    names = {n for d in data for n in d["joint_names"]}
    assert HOSTILE in names and "Right&Foot</script><!--" in names


def test_script_json_round_trips_and_closes_nothing():
    obj = {"a": "</script><!-- & \u2028 \u2029 >", "b": [1.5, float("nan"), float("inf")], "c": np.int64(3)}
    text = report.script_json(obj)
    assert not set("<>&") & set(text)
    assert "\u2028" not in text and "\u2029" not in text
    assert json.loads(text) == {"a": obj["a"], "b": [1.5, None, None], "c": 3}


def _summary_rows(page):
    section = page[
        page.index('<section id="summary">') : page.index("</section>", page.index('<section id="summary">'))
    ]
    rows = re.findall(r'<tr class="[^"]*summary-row[^"]*" data-clip="([^"]*)">(.*?)</tr>', section, re.S)
    out = []
    for clip, body in rows:
        cells = [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", body, re.S)]
        out.append((clip, cells))
    return out


def test_summary_is_worst_clip_first_with_frame_and_joint(page, clips):
    rows = _summary_rows(page)
    assert len(rows) == len(clips)
    header = re.findall(r"<th class=\"[^\"]*\" scope=\"col\">(.*?)</th>", page)[:12]
    i_max, i_frame, i_joint = header.index("pos. max (cm)"), header.index("worst frame"), header.index("worst joint")
    maxima = [float(cells[i_max]) for _, cells in rows]
    assert maxima == sorted(maxima, reverse=True)
    by_name = {c.source.split("/")[-1]: c.results["curves:tsne"].result.errors.to_json() for c in clips}
    worst_name = max(by_name, key=lambda k: by_name[k]["position_max_cm"])
    first_clip, first = rows[0]
    assert first_clip == report._h(worst_name)
    assert int(first[i_frame]) == by_name[worst_name]["position_max_frame"]
    assert first[i_joint] == report._h(by_name[worst_name]["position_max_joint"])
    assert 'class="worst summary-row"' in page
    # Clip sections follow the same order.
    order = [m for m in re.findall(r'<section class="clip" id="clip-\d+"><h2>(.*?)</h2>', page)]
    assert order == [clip for clip, _ in rows]


def test_every_method_is_in_the_clip_table_best_first(page, clips):
    section = page[page.index('<section class="clip"') :]
    section = section[: section.index("</section>")]
    table = section[section.index("<table>") : section.index("</table>")]
    methods = re.findall(r"<tr class=\"(?:best)?\" data-clip=\"[^\"]*\"><td>([^<]*)</td>", table)
    assert sorted(methods) == sorted(clips[0].results)
    maes = [
        float(re.sub(r"<[^>]+>", "", row[3]))
        for row in (
            re.findall(r"<td[^>]*>(.*?)</td>", r) for r in re.findall(r"<tr class=\"(?:best)?\".*?</tr>", table, re.S)
        )
    ]
    assert maes == sorted(maes)


def test_settings_and_versions_are_shown_escaped(page):
    section = page[page.index('<section id="settings">') :]
    assert "embedding" in section and "tsne" in section and np.__version__ in section
    assert "&lt;b&gt;bold?&lt;/b&gt;" in section and "<b>bold" not in page


def test_player_data_rounds_to_a_tenth_of_a_cm_and_keeps_every_key():
    ex = synthetic_extraction(n_frames=300, keys=[0, 7, 8, 101, 202, 299])
    data = report.player_data(ex, max_frames=50)
    frames = np.array(data["frames"])
    assert data["step"] == 6
    assert set(ex.key_rows) <= set(frames) and frames[0] == 0 and frames[-1] == 299
    assert np.all(np.diff(frames) > 0)
    J = len(ex.joint_names)
    orig = np.array(data["orig"]).reshape(len(frames), J, 3) / 10.0
    assert np.abs(orig - ex.positions[frames]).max() <= 0.05 + 1e-9
    rebuilt = np.array(data["rebuilt"]).reshape(len(frames), J, 3) / 10.0
    assert np.abs(rebuilt - ex.rebuilt_positions[frames]).max() <= 0.05 + 1e-9
    np.testing.assert_allclose(data["pos_err"], ex.position_error[frames], atol=1e-3)
    full = report.player_data(ex, max_frames=1000)
    assert full["step"] == 1 and full["frames"] == list(range(300))


def test_player_data_with_gaps_uses_null():
    base = synthetic_extraction(n_frames=40)
    P = base.positions.copy()
    P[5, 2, 1] = np.nan
    ex = make_extraction(P, base.rebuilt_positions, base.key_rows, position_error=base.position_error)
    data = report.player_data(ex)
    assert data["orig"][(5 * len(ex.joint_names) + 2) * 3 + 1] is None
    json.loads(report.script_json(data))


def test_single_extraction_and_figures(tmp_path):
    ex = synthetic_extraction(n_frames=120)
    page = report.render_report(ex, settings={}, versions={}, figures=True, generated="t")
    imgs = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(imgs) == 4 + 1  # curves, manifold, poses, errors; compression for all clips
    assert all(base64.b64decode(b).startswith(b"\x89PNG") for b in imgs)
    uniform = synthetic_extraction(n_frames=120, method="uniform")
    page = report.render_report([uniform], settings={}, versions={}, figures=True, generated="t")
    assert len(re.findall(r'<img src="data:image/png', page)) == 2 + 1  # no embedding: poses, errors


def test_write_report_is_atomic_and_checks_the_suffix(tmp_path, clips):
    path = tmp_path / "out" / "report.html"
    assert report.write_report(clips[:1], path, settings={}, versions={}, figures=False, generated="g") == path
    assert path.read_text(encoding="utf-8") == report.render_report(
        clips[:1], settings={}, versions={}, figures=False, generated="g"
    )
    assert [p.name for p in path.parent.iterdir()] == ["report.html"]
    with pytest.raises(ValueError, match="html"):
        report.write_report(clips[:1], tmp_path / "report.png", settings={}, versions={}, figures=False)
    with pytest.raises(ValueError, match="nothing to report"):
        report.render_report([], settings={}, versions={})


def test_marker_data_player_and_report():
    from builders import marker_extraction

    ex = marker_extraction()
    data = report.player_data(ex)
    assert data["parents"] == [-1] * len(ex.joint_names)
    assert None in data["orig"] and None not in data["root"]
    page = report.render_report(ex, settings={}, versions={}, figures=False, generated="t")
    assert "M0" in page


def test_marker_player_follows_the_markers_not_a_held_one():
    # C3D gap filling holds a lost marker where it was last seen: the camera used to follow
    # marker 0, and stopped with it. It follows the markers' median now.
    n = 200
    t = np.arange(n, dtype=float)
    P = (
        np.stack([np.zeros(6), np.linspace(2, 40, 6), np.zeros(6)], axis=1)[None]
        + np.stack([t, 0 * t, 0 * t], axis=1)[:, None]
    )  # y up, walking along x, 1 cm a frame
    P[100:, 0] = P[99, 0]  # marker 0 lost half way and held
    ex = make_extraction(
        P,
        P,
        [0, 50, 100, 150, n - 1],
        method="uniform",
        joint_names=tuple(f"M{i}" for i in range(6)),
        parents=None,
        position_error=np.zeros(n),
        channel_error=np.zeros(n),
    )
    data = report.player_data(ex)
    root_x = np.asarray(data["root"]).reshape(-1, 2)[:, 0] / 10.0  # tenths of a cm
    frames = np.asarray(data["frames"])
    np.testing.assert_allclose(root_x, t[frames], atol=0.1)
