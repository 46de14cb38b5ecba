"""keyposes.plot: each figure kind labels its axes, marks exactly the key frames, and saves.

The inputs are duck-typed extractions and comparisons built here from a synthetic stick
figure walking along +x (``synthetic_extraction``; the report tests reuse it).
"""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from keyposes import plot  # noqa: E402

JOINTS = (
    "Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot",
    "Spine", "Neck", "Head", "LeftArm", "LeftForeArm", "RightArm", "RightForeArm",
)
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 8, 10, 8, 12])


def walking_positions(n_frames=240, *, fps=120.0, speed_cm_s=120.0, heading_deg=0.0):
    """World joint positions (n_frames, 14, 3) in cm, y up, of a stick figure walking.

    The figure walks along +x (rotated by ``heading_deg`` about y), legs and arms swinging
    in the x-y plane, feet on the ground (y = 0) at the bottom of the stride.
    """
    t = np.arange(n_frames) / fps
    phase = 2 * np.pi * 1.0 * t
    P = np.zeros((n_frames, len(JOINTS), 3))
    root = np.stack([speed_cm_s * t, 95 + 2 * np.cos(2 * phase), np.zeros_like(t)], axis=1)
    P[:, 0] = root

    def limb(parent, angle, length, side_z):
        return P[:, parent] + np.stack([length * np.sin(angle), -length * np.cos(angle), np.full_like(angle, side_z)], 1)

    for hip, knee, foot, sign, z in ((1, 2, 3, 1, 10.0), (4, 5, 6, -1, -10.0)):
        P[:, hip] = P[:, 0] + [0, -5, z]
        thigh = sign * 0.45 * np.sin(phase)
        P[:, knee] = limb(hip, thigh, 45, 0) - [0, 0, 0]
        P[:, foot] = limb(knee, thigh - 0.35 * (1 + np.sin(phase + sign * 1.2)) * 0.5, 43, 0)
    P[:, 7] = P[:, 0] + [0, 25, 0]
    P[:, 8] = P[:, 7] + [3, 30, 0]
    P[:, 9] = P[:, 8] + [2, 15, 0]
    for sh, el, sign, z in ((10, 11, -1, 18.0), (12, 13, 1, -18.0)):
        P[:, sh] = P[:, 8] + [0, 0, z]
        P[:, el] = limb(sh, sign * 0.4 * np.sin(phase), 55, 0)
    P[..., 1] -= P[..., 1].min()
    if heading_deg:
        a = np.radians(heading_deg)
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        P = P @ R.T
    return P


def _interp(P, keys):
    t = np.arange(P.shape[0])
    flat = P.reshape(P.shape[0], -1)
    out = np.stack([np.interp(t, keys, flat[keys, c]) for c in range(flat.shape[1])], axis=1)
    return out.reshape(P.shape)


def synthetic_extraction(*, n_frames=240, keys=None, start=1, method="curves", embedding="tsne",
                         joint_names=JOINTS, source="walk/synthetic_walk.bvh", heading_deg=0.0, scale_error=1.0):
    """A duck-typed extraction (the pipeline's attributes) of the synthetic walk."""
    P = walking_positions(n_frames, heading_deg=heading_deg)
    if keys is None:
        keys = np.unique(np.r_[np.arange(0, n_frames, 17), n_frames - 1])
    keys = np.asarray(keys, dtype=np.int64)
    R = _interp(P, keys)
    # Exaggerate the rebuild error without moving the keys (error stays 0 there).
    R = P + scale_error * (R - P)
    dist = np.linalg.norm(P - R, axis=2)
    pe = dist.mean(axis=1)
    ce = 0.8 * pe + 0.01 * dist.max(axis=1)
    t = np.linspace(0, 4 * np.pi, n_frames)
    curves = np.stack([10 * np.sin(t), 8 * np.cos(0.5 * t), 5 * np.sin(1.5 * t + 0.3)], axis=1)
    rng = np.random.default_rng(0)
    Y = curves + rng.normal(0, 0.3, curves.shape)
    if method != "curves":
        Y = curves = None
    wf, wj = np.unravel_index(np.argmax(dist), dist.shape)
    record = {
        "source": source, "n_frames": n_frames + start, "frames_used": [start, start + n_frames], "fps": 120.0,
        "method": method, "embedding": embedding if method == "curves" else None, "features": "channels",
        "params": {}, "random_state": 0, "keys": (keys + start).tolist(), "n_keys": int(len(keys)),
        "compression_ratio": len(keys) / n_frames, "seconds": 0.25,
        "errors": {
            "mae": float(ce.mean()), "rmse": float(np.sqrt((ce ** 2).mean())), "max_abs": float(ce.max()),
            "max_abs_frame": int(np.argmax(ce) + start), "max_abs_channel": f"{joint_names[0]}.Xposition",
            "position_mean_cm": float(pe.mean()), "position_p99_cm": float(np.percentile(pe, 99)),
            "position_max_cm": float(dist.max()), "position_max_frame": int(wf + start),
            "position_max_joint": joint_names[wj],
        },
    }
    return SimpleNamespace(
        source=source, fps=120.0, start=start, joint_names=tuple(joint_names), parents=PARENTS.copy(),
        embedding_name=embedding if method == "curves" else None, method=method, Y=Y, curves=curves, keys=keys,
        positions=P, rebuilt_positions=R, channel_error=ce, position_error=pe, record=record,
    )


def synthetic_comparison(*, n_frames=240, source="walk/synthetic_walk.bvh", joint_names=JOINTS, scale=1.0):
    """A duck-typed comparison of four methods on the synthetic walk, same key count."""
    base = np.unique(np.r_[np.arange(0, n_frames, 17), n_frames - 1])
    k = len(base)
    uniform = np.unique(np.round(np.arange(k) * (n_frames - 1) / (k - 1)).astype(int))
    results = {
        "curves:tsne": synthetic_extraction(n_frames=n_frames, keys=base, source=source, joint_names=joint_names,
                                            scale_error=1.0 * scale),
        "uniform": synthetic_extraction(n_frames=n_frames, keys=uniform, method="uniform", source=source,
                                        joint_names=joint_names, scale_error=1.3 * scale),
        "quaternion": synthetic_extraction(n_frames=n_frames, keys=base, method="quaternion", source=source,
                                           joint_names=joint_names, scale_error=1.6 * scale),
        "optimal": synthetic_extraction(n_frames=n_frames, keys=base, method="optimal", source=source,
                                        joint_names=joint_names, scale_error=0.7 * scale),
    }
    counts = np.arange(2, 31)
    error_curves = {
        "uniform": (counts, 20.0 / counts),
        "optimal": (counts, 12.0 / counts),
        "curves:tsne": (np.array([k]), np.array([results["curves:tsne"].record["errors"]["mae"]])),
    }
    return SimpleNamespace(source=source, n_frames=n_frames, n_keys=k, results=results, error_curves=error_curves)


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
    np.testing.assert_array_equal(np.unique(xy[:, 0]), ex.start + ex.keys)
    np.testing.assert_allclose(np.sort(xy[:, 1]), np.sort(ex.curves[ex.keys].ravel()))
    assert f"{len(ex.keys)}" in keys_artist.get_label()


def test_curves_in_seconds(ex):
    ax = plot.plot_curves(ex, time="s")
    assert "(s)" in ax.get_xlabel()
    xy = _gid(ax.collections, "keys")[0].get_offsets()
    np.testing.assert_allclose(np.unique(xy[:, 0]), ex.keys / ex.fps)


def test_curves_need_an_embedding():
    with pytest.raises(ValueError, match="no embedding"):
        plot.plot_curves(synthetic_extraction(method="uniform"))
    with pytest.raises(ValueError, match="time"):
        plot.plot_curves(synthetic_extraction(), time="minutes")


def test_curves_draws_into_a_given_axes(ex):
    fig = plot._figure((4, 3))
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
    np.testing.assert_allclose(np.c_[xs, ys, zs], ex.Y[ex.keys])
    # The colour bar says what the colours mean.
    assert any("frame" in a.get_ylabel() for a in ax.figure.axes if a is not ax)


def test_manifold_of_the_smoothed_curves(ex):
    ax = plot.plot_manifold(ex, smoothed=True)
    xs, ys, zs = (np.asarray(a) for a in _gid(ax.collections, "keys")[0]._offsets3d)
    np.testing.assert_allclose(np.c_[xs, ys, zs], ex.curves[ex.keys])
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
    assert {str(ex.start + k) for k in ex.keys} <= labels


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
    for pa, pb in zip(_poses(a), _poses(b)):
        np.testing.assert_allclose(pa.get_segments(), pb.get_segments(), atol=1e-6)


@pytest.mark.parametrize("which", ["first", "even"])
def test_poses_cap_the_number_drawn_and_say_so(which):
    ex = synthetic_extraction(keys=np.arange(0, 240, 4))
    ax = plot.plot_poses(ex, max_poses=10, which=which)
    assert len(_poses(ax)) == 10
    labels = {t.get_text() for t in ax.texts}
    if which == "first":
        assert "first 10 of 60 keys" in ax.get_title()
        assert {str(ex.start + k) for k in ex.keys[:10]} <= labels
    else:
        assert "10 of 60 keys, evenly chosen" in ax.get_title()
        assert {str(ex.start + ex.keys[0]), str(ex.start + ex.keys[-1])} <= labels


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
    for ax, err in zip(fig.axes, (ex.channel_error, ex.position_error)):
        _assert_labelled(ax)
        (keys_artist,) = _gid(ax.collections, "keys")
        xy = keys_artist.get_offsets()
        np.testing.assert_array_equal(xy[:, 0], ex.start + ex.keys)
        np.testing.assert_allclose(xy[:, 1], err[ex.keys])
    assert "cm" in fig.axes[1].get_ylabel()
    assert ex.record["errors"]["position_max_joint"] in fig.axes[1].get_title()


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
    expected = sorted(100 * r.record["compression_ratio"] for c in comps for r in c.results.values())
    np.testing.assert_allclose(sorted(b.get_height() for b in bars), expected)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["synthetic_walk.bvh", "run.bvh"]


def test_mae_one_panel_per_clip_best_labelled():
    comps = [synthetic_comparison(), synthetic_comparison(n_frames=180, source="b/run.bvh", scale=2.0)]
    fig = plot.plot_mae(comps)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 2
    assert fig.legends and fig._suptitle is not None
    for ax, comp in zip(panels, comps):
        assert ax.get_title() and ax.get_ylabel() and ax.get_xlabel()
        heights = [b.get_height() for b in _gid(ax.patches, "bars")]
        np.testing.assert_allclose(heights, [r.record["errors"]["mae"] for r in comp.results.values()])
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


def test_kinds_cover_every_figure():
    assert set(plot.KINDS) == {"curves", "manifold", "poses", "errors", "compression", "mae"}
    assert all(callable(f) for f in plot.KINDS.values())


def test_importing_keyposes_pulls_in_no_matplotlib():
    code = ("import sys, keyposes, keyposes.plot, keyposes.report; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported eagerly'")
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------- real clip


def test_poses_of_a_real_cmu_walk(shared_data):
    io = pytest.importorskip("keyposes.io")
    kinematics = pytest.importorskip("keyposes.kinematics")
    motion = io.read(shared_data / "cmu" / "02_01.bvh")
    P = np.asarray(kinematics.joint_positions(motion), dtype=float)[1:] * motion.cm_per_unit
    keys = np.unique(np.round(np.linspace(0, len(P) - 1, 12)).astype(int))
    ex = SimpleNamespace(
        source=str(shared_data / "cmu" / "02_01.bvh"), fps=motion.fps, start=1,
        joint_names=motion.skeleton.names, parents=motion.skeleton.parents, embedding_name=None, method="uniform",
        Y=None, curves=None, keys=keys, positions=P, rebuilt_positions=P,
        channel_error=np.zeros(len(P)), position_error=np.zeros(len(P)), record={},
    )
    ax = plot.plot_poses(ex)
    poses = _poses(ax)
    assert len(poses) == 12
    heights = [np.ptp(np.asarray(p.get_segments())[..., 1]) for p in poses]
    assert 130 < np.median(heights) < 200  # a person, in cm
    roots = [np.asarray(p.get_segments())[0, 1, 0] for p in poses]
    assert np.all(np.diff(roots) > 0)


# --------------------------------------------------------------------------- marker data


def marker_extraction():
    """Marker data as the pipeline gives it: no skeleton (parents None), gaps as NaN."""
    ex = synthetic_extraction(method="uniform")
    ex.parents = None
    ex.joint_names = tuple(f"M{i}" for i in range(len(JOINTS)))
    P = ex.positions.copy()
    P[10:30, 0] = np.nan  # the first marker (the would-be root) drops out
    P[50, :] = np.nan  # a frame with nothing visible
    ex.positions = P
    pe = ex.position_error.copy()
    pe[50] = np.nan
    ex.position_error = pe
    return ex


def test_marker_data_draws_points_and_tolerates_gaps():
    ex = marker_extraction()
    ex.keys = np.array([0, 20, 50, 100, 239])
    ax = plot.plot_poses(ex)
    poses = _poses(ax)
    assert len(poses) == 5
    offsets = np.asarray(poses[1].get_offsets())
    assert offsets.shape == (len(ex.joint_names), 2)
    assert np.isfinite(offsets[1:]).all()  # the gap in marker 0 does not blank the others
    fig = plot.plot_errors(ex)
    np.testing.assert_array_equal(_gid(fig.axes[1].collections, "keys")[0].get_offsets()[:, 0], ex.start + ex.keys)


# --------------------------------------------------------------------------- skeleton conventions

SUFFIX_JOINTS = (
    "joint_Root", "Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "UpperLeg_R", "LowerLeg_R", "Foot_R",
    "Spine", "Neck", "Head", "UpperArm_L", "LowerArm_L", "UpperArm_R", "LowerArm_R",
)


def static_root_extraction(**kw):
    """The synthetic walk under an extra root joint that stays at the origin (as Bandai-Namco's
    ``joint_Root`` above ``Hips``), joints named with ``_L`` / ``_R`` suffixes."""
    ex = synthetic_extraction(method="uniform", **kw)
    n = ex.positions.shape[0]
    ex.positions = np.concatenate([np.zeros((n, 1, 3)), ex.positions], axis=1)
    ex.rebuilt_positions = np.concatenate([np.zeros((n, 1, 3)), ex.rebuilt_positions], axis=1)
    ex.parents = np.r_[-1, PARENTS + 1]
    ex.parents[1] = 0
    ex.joint_names = SUFFIX_JOINTS
    return ex


@pytest.mark.parametrize("name, side", [
    ("LeftUpLeg", "left"), ("RightHand", "right"), ("left_arm", "left"), ("LHipJoint", "left"),
    ("RThumb", "right"), ("lShldr", "left"), ("rThigh", "right"), ("l_hip", "left"), ("R_Hand", "right"),
    ("Hand_L", "left"), ("UpperLeg_R", "right"), ("hand.L", "left"), ("foot.r", "right"), ("Bip01 L Thigh", "left"),
    ("mixamorig:RightArm", "right"), ("lhumerus", "left"), ("rfoot", "right"), ("LEFT_KNEE", "left"),
    ("Hips", "centre"), ("joint_Root", "centre"), ("LowerBack", "centre"), ("lowerback", "centre"),
    ("Root", "centre"), ("Spine1", "centre"), ("Head", "centre"), ("LOWERNECK", "centre"),
])
def test_side_conventions(name, side):
    assert plot._side(name) == side


def test_poses_skip_a_static_root_above_the_travelling_hips():
    keys = np.arange(0, 240, 40)
    ex = static_root_extraction(keys=keys)
    ax = plot.plot_poses(ex)
    assert ax.get_xlabel().startswith("side view")  # the body walks 240 cm, though joint 0 stays put
    poses = _poses(ax)
    assert len(poses) == len(keys)
    # Exactly the skeleton below the hips, drawn as without the extra root: no bone to it.
    plain = _poses(plot.plot_poses(synthetic_extraction(method="uniform", keys=keys)))
    for p, q in zip(poses, plain):
        assert len(p.get_segments()) == len(PARENTS) - 1
        np.testing.assert_allclose(p.get_segments(), q.get_segments(), atol=1e-6)
        lengths = np.linalg.norm(np.diff(np.asarray(p.get_segments()), axis=1)[:, 0], axis=1)
        assert lengths.max() < 60.0  # the longest bone (an arm) is 55 cm; hips-to-origin is not drawn
    # _L / _R suffixes are coloured as sides.
    from matplotlib.colors import to_hex

    colours = {to_hex(c) for c in poses[0].get_colors()}
    assert {plot.SIDE_COLORS["left"], plot.SIDE_COLORS["right"], plot.SIDE_COLORS["centre"]} <= colours
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["left limbs", "right limbs", "spine / head"]


def test_body_root_walks_down_from_a_static_root_only():
    ex = static_root_extraction()
    assert plot._body_root(ex.positions, ex.parents) == 1
    plain = synthetic_extraction()
    assert plot._body_root(plain.positions, plain.parents) == 0
    # Hips pinned in place (an in-place loop): the hips stay the root, the legs are kept.
    P = plain.positions - plain.positions[:, :1] + [0.0, 95.0, 0.0]
    assert plot._body_root(P, plain.parents) == 0
    assert plot._body_root(P[:1], plain.parents) == 0  # one frame: nothing moves
    # Without a skeleton (the report), a static joint 0 does not pin the camera either.
    along, view = plot._camera_axes(ex.positions)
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
        if id(artist) in undrawn or not artist.get_visible() or (
                isinstance(artist, Text) and not artist.get_text().strip()):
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
