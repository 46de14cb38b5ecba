"""keyposes.plot: each figure kind labels its axes, marks exactly the key frames, and saves.

The inputs are real extractions and comparisons of a synthetic stick figure walking along +x
(``tests/builders.py``; the report tests use them too).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from keyposes import body, plot  # noqa: E402
from keyposes.plot import _style  # noqa: E402

from builders import (  # noqa: E402
    PARENTS,
    make_extraction,
    marker_extraction,
    static_root_extraction,
    synthetic_comparison,
    synthetic_extraction,
)


@pytest.fixture
def ex():
    return synthetic_extraction()


def _gid(artists, gid):
    return [a for a in artists if a.get_gid() == gid]


def _assert_labelled(ax):
    assert ax.get_title().strip()
    assert ax.get_xlabel().strip() and ax.get_ylabel().strip()
    assert ax.get_legend() is not None and ax.get_legend().get_texts()


# --------------------------------------------------------------------------- curves


def test_curves_marks_each_key_on_each_curve(ex):
    ax = plot.plot_curves(ex)
    _assert_labelled(ax)
    assert "frame" in ax.get_xlabel()
    (keys_artist,) = _gid(ax.collections, "keys")
    xy = keys_artist.get_offsets()
    assert len(xy) == 3 * len(ex.keys)
    np.testing.assert_array_equal(np.unique(xy[:, 0]), ex.keys)
    np.testing.assert_allclose(np.sort(xy[:, 1]), np.sort(ex.curves[ex.key_rows].ravel()))
    assert f"{len(ex.keys)}" in keys_artist.get_label()


def test_curves_in_seconds(ex):
    ax = plot.plot_curves(ex, time="s")
    assert "(s)" in ax.get_xlabel()
    xy = _gid(ax.collections, "keys")[0].get_offsets()
    np.testing.assert_allclose(np.unique(xy[:, 0]), ex.key_rows / ex.fps)


def test_curves_need_an_embedding():
    with pytest.raises(ValueError, match="no embedding"):
        plot.plot_curves(synthetic_extraction(method="uniform"))
    with pytest.raises(ValueError, match="time"):
        plot.plot_curves(synthetic_extraction(), time="minutes")


def test_curves_draws_into_a_given_axes(ex):
    fig = _style._figure((4, 3))
    ax = fig.add_subplot()
    assert plot.plot_curves(ex, ax=ax) is ax


# --------------------------------------------------------------------------- manifold


def test_manifold_marks_the_keys_in_3d(ex):
    ax = plot.plot_manifold(ex)
    assert ax.name == "3d"
    _assert_labelled(ax)
    assert ax.get_zlabel().strip()
    (keys_artist,) = _gid(ax.collections, "keys")
    xs, ys, zs = (np.asarray(a) for a in keys_artist._offsets3d)
    np.testing.assert_allclose(np.c_[xs, ys, zs], ex.Y[ex.key_rows])
    # The colour bar says what the colours mean.
    assert any("frame" in a.get_ylabel() for a in ax.figure.axes if a is not ax)


def test_manifold_of_the_smoothed_curves(ex):
    ax = plot.plot_manifold(ex, smoothed=True)
    xs, ys, zs = (np.asarray(a) for a in _gid(ax.collections, "keys")[0]._offsets3d)
    np.testing.assert_allclose(np.c_[xs, ys, zs], ex.curves[ex.key_rows])
    assert "smoothed" in ax.get_title()


# --------------------------------------------------------------------------- poses


def _poses(ax):
    return _gid(ax.collections, "pose")


def test_poses_one_skeleton_per_key_labelled_by_frame(ex):
    ax = plot.plot_poses(ex)
    _assert_labelled(ax)
    poses = _poses(ax)
    assert len(poses) == len(ex.keys)
    n_bones = int((ex.parents >= 0).sum())
    assert all(len(p.get_segments()) == n_bones for p in poses)
    labels = {t.get_text() for t in ax.texts}
    assert {str(k) for k in ex.keys} <= labels


def test_poses_are_spread_left_to_right_and_stand_on_the_ground(ex):
    ax = plot.plot_poses(ex, per_row=100)
    roots = []
    for p in _poses(ax):
        segs = np.asarray(p.get_segments())
        roots.append(segs[0, 1])  # first bone's parent end is the root
        assert abs(segs[..., 1].min()) < 5.0  # feet within 5 cm of the ground line
        height = np.ptp(segs[..., 1])
        assert 120 < height < 220  # drawn in cm at true scale
    roots = np.array(roots)
    assert np.all(np.diff(roots[:, 0]) > 0)
    # Never overlapping: neighbours at least one body width apart.
    widths = [np.ptp(np.asarray(p.get_segments())[..., 0]) for p in _poses(ax)]
    assert np.diff(roots[:, 0]).min() >= 0.9 * np.percentile(widths, 50)


def test_poses_camera_follows_the_travel_direction():
    a = plot.plot_poses(synthetic_extraction(heading_deg=0.0))
    b = plot.plot_poses(synthetic_extraction(heading_deg=70.0))
    for pa, pb in zip(_poses(a), _poses(b), strict=False):
        np.testing.assert_allclose(pa.get_segments(), pb.get_segments(), atol=1e-6)


@pytest.mark.parametrize("which", ["first", "even"])
def test_poses_cap_the_number_drawn_and_say_so(which):
    ex = synthetic_extraction(keys=np.arange(0, 240, 4))
    ax = plot.plot_poses(ex, max_poses=10, which=which)
    assert len(_poses(ax)) == 10
    labels = {t.get_text() for t in ax.texts}
    if which == "first":
        assert "first 10 of 60 keys" in ax.get_title()
        assert {str(k) for k in ex.keys[:10]} <= labels
    else:
        assert "10 of 60 keys, evenly chosen" in ax.get_title()
        assert {str(ex.keys[0]), str(ex.keys[-1])} <= labels


def test_poses_wrap_into_rows():
    ex = synthetic_extraction(keys=np.arange(0, 240, 8))
    ax = plot.plot_poses(ex, per_row=10)
    bottoms = np.sort([np.asarray(p.get_segments())[..., 1].min() for p in _poses(ax)])
    n_rows = 1 + int((np.diff(bottoms) > 50.0).sum())  # rows are a body height and more apart
    assert n_rows == 3


# --------------------------------------------------------------------------- errors


def test_errors_over_time_mark_the_keys(ex):
    fig = plot.plot_errors(ex)
    assert len(fig.axes) == 2
    for ax, err in zip(fig.axes, (ex.channel_error, ex.position_error), strict=False):
        _assert_labelled(ax)
        (keys_artist,) = _gid(ax.collections, "keys")
        xy = keys_artist.get_offsets()
        np.testing.assert_array_equal(xy[:, 0], ex.keys)
        np.testing.assert_allclose(xy[:, 1], err[ex.key_rows])
    assert "cm" in fig.axes[1].get_ylabel()
    assert ex.result.errors.position_max_joint in fig.axes[1].get_title()


def test_errors_with_a_comparison_show_every_method_against_the_optimum():
    comp = synthetic_comparison()
    ex = comp.results["curves:tsne"]
    fig = plot.plot_errors(ex, comp)
    assert len(fig.axes) == 3
    ax = fig.axes[2]
    _assert_labelled(ax)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for name in list(comp.error_curves) + ["quaternion"]:
        assert plot.method_label(name) in labels
    optimal = [line for line in ax.get_lines() if line.get_label() == plot.method_label("optimal")]
    assert len(optimal) == 1 and optimal[0].get_linestyle() == "--"
    np.testing.assert_allclose(optimal[0].get_ydata(), comp.error_curves["optimal"][1])


# --------------------------------------------------------------------------- bars


def test_compression_bars_are_the_ratios():
    comps = [synthetic_comparison(), synthetic_comparison(n_frames=180, source="b/run.bvh")]
    ax = plot.plot_compression(comps)
    _assert_labelled(ax)
    bars = _gid(ax.patches, "bars")
    assert len(bars) == 2 * 4
    expected = sorted(100 * r.result.compression_ratio for c in comps for r in c.results.values())
    np.testing.assert_allclose(sorted(b.get_height() for b in bars), expected)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["synthetic_walk.bvh", "run.bvh"]


def test_mae_one_panel_per_clip_best_labelled():
    comps = [synthetic_comparison(), synthetic_comparison(n_frames=180, source="b/run.bvh", scale=2.0)]
    fig = plot.plot_mae(comps)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 2
    assert fig.legends and fig._suptitle is not None
    for ax, comp in zip(panels, comps, strict=False):
        assert ax.get_title() and ax.get_ylabel() and ax.get_xlabel()
        heights = [b.get_height() for b in _gid(ax.patches, "bars")]
        np.testing.assert_allclose(heights, [r.result.errors.mae for r in comp.results.values()])
        best = [t for t in ax.texts if t.get_text().startswith("best")]
        assert len(best) == 1
        assert float(best[0].get_text().split("\n")[1]) == pytest.approx(min(heights), rel=1e-2)


def test_bars_accept_single_extractions(ex):
    ax = plot.plot_compression(ex)
    assert len(_gid(ax.patches, "bars")) == 1


# --------------------------------------------------------------------------- save


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_save_by_suffix(tmp_path, ex, suffix, magic):
    path = tmp_path / "sub" / f"curves{suffix}"
    assert plot.save(plot.plot_curves(ex), path) == path  # an Axes is saved through its figure
    assert path.read_bytes().startswith(magic)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left


def test_save_refuses_other_suffixes_and_writes_nothing(tmp_path, ex):
    fig = plot.plot_errors(ex)
    for name in ("errors.jpg", "errors", "errors.png.bak"):
        with pytest.raises(ValueError, match=r"\.png, \.svg, \.pdf"):
            plot.save(fig, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_save_replaces_an_existing_file(tmp_path, ex):
    path = tmp_path / "f.svg"
    path.write_text("old")
    plot.save(plot.plot_poses(ex), path)
    assert path.read_bytes().startswith(b"<?xml")


@pytest.mark.parametrize("kind", sorted(plot.KINDS))
def test_every_kind_draws_its_input(kind, ex, tmp_path):
    # compression and mae take comparisons; the others one extraction
    arg = [synthetic_comparison()] if kind in ("compression", "mae") else ex
    drawn = plot.KINDS[kind](arg)
    figure = getattr(drawn, "figure", drawn)
    assert figure.get_axes() and any(a.has_data() for a in figure.get_axes())
    assert plot.save(drawn, tmp_path / f"{kind}.png").stat().st_size > 0


def test_importing_keyposes_pulls_in_no_matplotlib():
    code = (
        "import sys, keyposes, keyposes.plot, keyposes.report; "
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported eagerly'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------- real clip


def test_poses_of_a_real_cmu_walk(shared_data):
    io = pytest.importorskip("keyposes.io")
    kinematics = pytest.importorskip("keyposes.kinematics")
    motion = io.read(shared_data / "cmu" / "02_01.bvh")
    P = np.asarray(kinematics.joint_positions(motion), dtype=float)[1:] * motion.cm_per_unit
    keys = np.unique(np.round(np.linspace(0, len(P) - 1, 12)).astype(int))
    ex = make_extraction(
        P,
        P + 0.5,
        keys,
        method="uniform",
        joint_names=motion.skeleton.names,
        parents=motion.skeleton.parents,
        source=str(shared_data / "cmu" / "02_01.bvh"),
        fps=motion.fps,
    )
    ax = plot.plot_poses(ex)
    poses = _poses(ax)
    assert len(poses) == 12
    heights = [np.ptp(np.asarray(p.get_segments())[..., 1]) for p in poses]
    assert 130 < np.median(heights) < 200  # a person, in cm
    roots = [np.asarray(p.get_segments())[0, 1, 0] for p in poses]
    assert np.all(np.diff(roots) > 0)


# --------------------------------------------------------------------------- marker data


def test_marker_data_draws_points_and_tolerates_gaps():
    ex = marker_extraction(keys=[0, 20, 50, 100, 239])
    ax = plot.plot_poses(ex)
    poses = _poses(ax)
    assert len(poses) == 5
    offsets = np.asarray(poses[1].get_offsets())
    assert offsets.shape == (len(ex.joint_names), 2)
    assert np.isfinite(offsets[1:]).all()  # the gap in marker 0 does not blank the others
    fig = plot.plot_errors(ex)
    np.testing.assert_array_equal(_gid(fig.axes[1].collections, "keys")[0].get_offsets()[:, 0], ex.keys)


# --------------------------------------------------------------------------- skeleton conventions


@pytest.mark.parametrize(
    "name, side",
    [
        ("LeftUpLeg", "left"),
        ("RightHand", "right"),
        ("left_arm", "left"),
        ("LHipJoint", "left"),
        ("RThumb", "right"),
        ("lShldr", "left"),
        ("rThigh", "right"),
        ("l_hip", "left"),
        ("R_Hand", "right"),
        ("Hand_L", "left"),
        ("UpperLeg_R", "right"),
        ("hand.L", "left"),
        ("foot.r", "right"),
        ("Bip01 L Thigh", "left"),
        ("mixamorig:RightArm", "right"),
        ("lhumerus", "left"),
        ("rfoot", "right"),
        ("LEFT_KNEE", "left"),
        ("Hips", "centre"),
        ("joint_Root", "centre"),
        ("LowerBack", "centre"),
        ("lowerback", "centre"),
        ("Root", "centre"),
        ("Spine1", "centre"),
        ("Head", "centre"),
        ("LOWERNECK", "centre"),
    ],
)
def test_side_conventions(name, side):
    assert body.side(name) == side


def test_poses_skip_a_static_root_above_the_travelling_hips():
    keys = np.arange(0, 240, 40)
    ex = static_root_extraction(keys=keys)
    ax = plot.plot_poses(ex)
    assert ax.get_xlabel().startswith("side view")  # the body walks 240 cm, though joint 0 stays put
    poses = _poses(ax)
    assert len(poses) == len(keys)
    # Exactly the skeleton below the hips, drawn as without the extra root: no bone to it.
    plain = _poses(plot.plot_poses(synthetic_extraction(method="uniform", keys=keys)))
    for p, q in zip(poses, plain, strict=False):
        assert len(p.get_segments()) == len(PARENTS) - 1
        np.testing.assert_allclose(p.get_segments(), q.get_segments(), atol=1e-6)
        lengths = np.linalg.norm(np.diff(np.asarray(p.get_segments()), axis=1)[:, 0], axis=1)
        assert lengths.max() < 60.0  # the longest bone (an arm) is 55 cm; hips-to-origin is not drawn
    # _L / _R suffixes are coloured as sides.
    from matplotlib.colors import to_hex

    colours = {to_hex(c) for c in poses[0].get_colors()}
    assert {_style.SIDE_COLORS["left"], _style.SIDE_COLORS["right"], _style.SIDE_COLORS["centre"]} <= colours
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["left limbs", "right limbs", "spine / head"]


def test_body_root_walks_down_from_a_static_root_only():
    ex = static_root_extraction()
    assert body.body_root(ex.positions, ex.parents) == 1
    plain = synthetic_extraction()
    assert body.body_root(plain.positions, plain.parents) == 0
    # Hips pinned in place (an in-place loop): the hips stay the root, the legs are kept.
    P = plain.positions - plain.positions[:, :1] + [0.0, 95.0, 0.0]
    assert body.body_root(P, plain.parents) == 0
    assert body.body_root(P[:1], plain.parents) == 0  # one frame: nothing moves
    # Without a skeleton (the report), a static joint 0 does not pin the camera either.
    along, view = body.camera_axes(ex.positions)
    assert view.startswith("side view")
    np.testing.assert_allclose(np.abs(along), [1.0, 0.0, 0.0], atol=1e-6)


def test_scale_bar_clear_of_the_first_pose():
    for ex in (synthetic_extraction(), static_root_extraction(), synthetic_extraction(keys=np.arange(0, 240, 8))):
        ax = plot.plot_poses(ex, per_row=10)
        (bar,) = [line for line in ax.get_lines() if line.get_gid() == "scale_bar"]
        leftmost = min(np.asarray(p.get_segments())[..., 0].min() for p in _poses(ax))
        assert bar.get_xdata().max() < leftmost - 5.0
        ax.figure.draw_without_rendering()
        (label,) = [t for t in ax.texts if t.get_text() == "1 m"]
        x_pose = ax.transData.transform([[leftmost, 0.0]])[0, 0]
        assert label.get_window_extent().x1 < x_pose


# --------------------------------------------------------------------------- text fits the figure


def _outside(fig):
    """Texts and legends of ``fig`` that reach past its edges once drawn."""
    from matplotlib.text import Text

    fig.draw_without_rendering()
    W, H = fig.bbox.width, fig.bbox.height
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    # Tick labels of ticks outside the view are kept but not drawn.
    undrawn = set()
    for a in fig.axes:
        for axis in (a.xaxis, a.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - 1e-9 * abs(hi - lo) <= tick.get_loc() <= hi + 1e-9 * abs(hi - lo):
                    undrawn |= {id(tick.label1), id(tick.label2)}
    bad = []
    for artist in list(fig.findobj(Text)) + legends:
        if (
            id(artist) in undrawn
            or not artist.get_visible()
            or (isinstance(artist, Text) and not artist.get_text().strip())
        ):
            continue
        bb = artist.get_window_extent()
        if bb.x0 < -1 or bb.y0 < -1 or bb.x1 > W + 1 or bb.y1 > H + 1:
            bad.append(artist.get_text() if isinstance(artist, Text) else "legend")
    return bad


def _many_methods(comp):
    """A comparison with six methods, long labels included, as ``--embeddings pca`` gives."""
    extra = {"saliency": "saliency", "greedy": "greedy"}
    for name, method in extra.items():
        comp.results[name] = synthetic_extraction(method=method, source=comp.source, scale_error=1.2)
    return comp


@pytest.mark.parametrize("n_clips", [1, 3])
def test_titles_and_legends_fit_the_figure(n_clips):
    comps = [_many_methods(synthetic_comparison(source=f"cmu/0{i}_01_a_rather_long_name.bvh")) for i in range(n_clips)]
    figures = {
        "mae": plot.plot_mae(comps),
        "compression": plot.plot_compression(comps).figure,
        "errors": plot.plot_errors(comps[0].results["curves:tsne"], comps[0]),
        "curves": plot.plot_curves(comps[0].results["curves:tsne"]).figure,
        "poses": plot.plot_poses(synthetic_extraction(keys=[0, 120])).figure,
    }
    for kind, fig in figures.items():
        assert _outside(fig) == [], kind
    # The long title was wrapped, not shortened.
    title = figures["mae"]._suptitle.get_text()
    assert "mean absolute channel error" in title.replace("\n", " ")


# --------------------------------------------------------------------------- legends off the data


def _points_under_legend(ax):
    """Data points (line vertices and scatter points, in display coordinates) that ``ax``'s
    legend covers once drawn."""
    ax.figure.draw_without_rendering()
    box = ax.get_legend().get_window_extent()
    pts = [ln.get_transform().transform(ln.get_xydata()) for ln in ax.get_lines() if len(ln.get_xydata())]
    pts += [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections if len(c.get_offsets())]
    xy = np.concatenate(pts)
    xy = xy[np.isfinite(xy).all(axis=1)]
    inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
    return int(inside.sum())


def test_curves_legend_is_outside_the_axes_on_a_short_clip(ex):
    ax = plot.plot_curves(ex)
    ax.figure.draw_without_rendering()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    assert _outside(ax.figure) == []


def test_errors_legends_and_notes_cover_no_data_even_with_a_peak_at_the_end(ex):
    pe = np.asarray(ex.position_error, dtype=float).copy()
    pe[-3:] = 1.5 * np.nanmax(pe)  # the worst frames at the right edge, under the legend's corner
    ce = np.asarray(ex.channel_error, dtype=float).copy()
    ce[-3:] = 1.5 * np.nanmax(ce)
    peaked = make_extraction(ex.positions, ex.rebuilt_positions, ex.key_rows, position_error=pe, channel_error=ce)
    fig = plot.plot_errors(peaked)
    for ax in fig.axes[:2]:
        assert _points_under_legend(ax) == 0
        note = _gid(ax.texts, "worst_note")[0]
        box = note.get_window_extent()
        line = ax.get_lines()[0]
        xy = line.get_transform().transform(line.get_xydata())
        assert not ((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)).any()


def test_poses_legend_sits_above_the_poses(ex):
    # arms raised to the top of the row: the legend must not sit on them
    ax = plot.plot_poses(ex)
    ax.figure.draw_without_rendering()
    assert ax.get_legend().get_window_extent().y0 >= ax.get_window_extent().y1 - 1
    assert _points_under_legend(ax) == 0


def test_marker_poses_sit_over_their_labels_when_the_first_marker_is_held():
    # C3D gap filling holds a lost marker where it was last seen. The poses used to be placed
    # around marker 0, so once it was held every later pose was drawn metres from its label.
    rng = np.random.default_rng(1)
    n = 240
    t = np.arange(n)
    leg = np.stack([np.zeros(6), np.zeros(6), np.linspace(2, 40, 6)], axis=1)  # z up, cm
    P = leg[None] + np.stack([t * 1.0, 8.0 * np.sin(t / 15.0), 0 * t], axis=1)[:, None]
    P = P + rng.normal(0, 0.5, (n, 6, 3))
    P[120:, 0] = P[119, 0]  # marker 0 lost half way and held
    keys = np.arange(0, n, 30)
    held = make_extraction(
        P,
        P,
        keys,
        method="uniform",
        joint_names=tuple(f"M{i}" for i in range(6)),
        parents=None,
        position_error=np.zeros(n),
        channel_error=np.zeros(n),
    )
    ax = plot.plot_poses(held)
    labels = {int(tx.get_text()): tx.get_position()[0] for tx in ax.texts if tx.get_text().isdigit()}
    slots = sorted(labels.values())
    half_gap = 0.5 * min(np.diff(slots))
    for pose, k in zip(_poses(ax), keys, strict=True):
        x = np.asarray(pose.get_offsets())[:, 0]
        assert abs(np.median(x) - labels[held.start + int(k)]) < half_gap
