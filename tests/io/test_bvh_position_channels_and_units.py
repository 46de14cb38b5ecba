"""Issue 14 items 1 and 2: how position channels on non-root joints are meant, and decimetres.

The minimal files reproduce what the MakeHuman exports (makehumancommunity/makehuman @ a8bc2d54,
``data/poses/tpose.bvh``: 6 channels on most joints, position values near 0 that add to the
OFFSET, a 16.4-unit skeleton in decimetres) and what Bandai Namco and Brekel write (position
channels that repeat the OFFSET).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from keyposes.io import read
from keyposes.kinematics import bone_lengths, joint_positions, local_translations
from keyposes.motion import Skeleton
from keyposes.reference import position_channel_reading
from keyposes.units import UNITS, detect_length_unit, detect_length_unit_detail

SIX = "CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation"


def chain_bvh(offsets, frames) -> str:
    """A chain of joints with 6 channels each; ``frames`` of shape (n_frames, 6 * n_joints)."""
    lines = ["HIERARCHY"]
    for i, off in enumerate(offsets):
        lines += [("ROOT" if i == 0 else "JOINT") + f" j{i}", "{", "OFFSET " + " ".join(map(str, off)), SIX]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * len(offsets)
    lines += ["MOTION", f"Frames: {len(frames)}", "Frame Time: 0.041667"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in frames]
    return "\n".join(lines) + "\n"


# A 16.4-unit chain (with its End Site's 1 unit), like MakeHuman's 16.4-unit default human.
OFFSETS = [(0.0, 0.6394, 0.6314), (0.0, 4.0, 0.0), (0.0, 5.0, 0.0), (0.0, 4.4, 0.0), (0.0, 2.0, 0.0)]


def test_makehuman_style_positions_add_to_the_offsets(tmp_path):
    rng = np.random.default_rng(0)
    n = len(OFFSETS)
    frames = np.zeros((3, 6 * n))
    frames[:, 0:3] = OFFSETS[0]  # the root's translation is absolute, as in MakeHuman's files
    for j in range(1, n):
        frames[:, 6 * j : 6 * j + 3] = rng.normal(0, 1e-4, (3, 3))  # "0.000001"-style noise
    frames[:, 6 * 2 + 5] = 30.0  # a bend, so the pose is not the rest pose
    path = tmp_path / "mh.bvh"
    path.write_text(chain_bvh(OFFSETS, frames))
    m = read(path)
    assert m.meta["position_channels"]["reading"] == "additive"
    assert m.skeleton.additive_positions == (False,) + (True,) * (n - 1)
    err = m.meta["position_channels"]["bone_length_error"]
    assert err["additive"] < 1e-3 < 0.9 < err["absolute"]
    # bones keep the OFFSETs' lengths: the pose does not collapse (it did under "replace")
    lengths = bone_lengths(joint_positions(m), m.skeleton.parents)
    np.testing.assert_allclose(lengths[:, 1:], np.linalg.norm(OFFSETS[1:], axis=1)[None].repeat(3, 0), atol=1e-3)
    # and it is 16.4 units tall: decimetres, 164 cm, with high confidence
    assert m.length_unit == "dm" and m.cm_per_unit == 10.0
    d = m.meta["length_unit_detection"]
    assert d["height_cm"] == pytest.approx(164)
    assert d["confidence"] == "high" and d["source"] == "detected" and d["margin"] > 1.2
    # a round trip through the writer keeps the values, and the reading is found again
    from keyposes.io import write

    again = read(write(m, tmp_path / "again.bvh"))
    assert again.skeleton.additive_positions == m.skeleton.additive_positions


def test_bandai_style_positions_replace_the_offsets(tmp_path):
    n = len(OFFSETS)
    frames = np.zeros((2, 6 * n))
    for j in range(n):
        frames[:, 6 * j : 6 * j + 3] = OFFSETS[j]  # the offset repeated, as Bandai and Brekel do
    frames[1, 6 * 3 + 3] = 45.0
    path = tmp_path / "bandai.bvh"
    path.write_text(chain_bvh([(10 * a, 10 * b, 10 * c) for a, b, c in OFFSETS], frames * 10))
    m = read(path)
    assert m.meta["position_channels"]["reading"] == "absolute"
    assert m.skeleton.additive_positions == ()
    lengths = bone_lengths(joint_positions(m), m.skeleton.parents)
    np.testing.assert_allclose(lengths[:, 1:], 10 * np.linalg.norm(OFFSETS[1:], axis=1)[None].repeat(2, 0))


def test_zero_offsets_keep_the_bvh_convention():
    sk = Skeleton(
        names=("r", "a"),
        parents=np.array([-1, 0]),
        offsets=np.zeros((2, 3)),
        channels=(("Xposition", "Yposition", "Zposition"), ("Xposition", "Yposition", "Zposition")),
    )
    reading = position_channel_reading(sk, np.array([[0, 0, 0, 1, 2, 3.0]]))
    assert reading is not None and reading["reading"] == "absolute"
    assert position_channel_reading(dataclasses.replace(sk, channels=(sk.channels[0], ())), np.zeros((1, 3))) is None


def test_additive_translations_are_offset_plus_channels():
    sk = Skeleton(
        names=("r", "a"),
        parents=np.array([-1, 0]),
        offsets=np.array([[0, 0, 0], [1, 2, 3.0]]),
        channels=((), ("Yposition",)),
        additive_positions=(False, True),
    )
    from keyposes.motion import Motion

    m = Motion(values=np.array([[0.5]]), frame_time=0.1, skeleton=sk)
    np.testing.assert_array_equal(local_translations(m)[0, 1], [1, 2.5, 3])
    m2 = m.replace(skeleton=dataclasses.replace(sk, additive_positions=()))
    np.testing.assert_array_equal(local_translations(m2)[0, 1], [1, 0.5, 3])
    with pytest.raises(ValueError, match="one entry per joint"):
        dataclasses.replace(sk, additive_positions=(True,))


def test_bandai_and_brekel_positions_unchanged(shared_data):
    files = sorted((shared_data / "other" / "bandai_namco").glob("*.bvh"))
    files += sorted((shared_data / "other" / "brekel").glob("*.bvh"))
    assert files
    for path in files:
        m = read(path)
        assert m.meta["position_channels"]["reading"] == "absolute", path.name
        assert m.skeleton.additive_positions == ()
        # positions are exactly those of the rule the reader had before (channels replace)
        sk = m.skeleton
        starts = sk.channel_offsets()
        t = np.broadcast_to(sk.offsets, (m.n_frames,) + sk.offsets.shape).copy()
        for j in range(sk.n_joints):
            for i, c in enumerate(sk.channels[j]):
                if c.endswith("position"):
                    t[:, j, "XYZ".index(c[0])] = m.values[:, starts[j] + i]
        np.testing.assert_array_equal(local_translations(m), t)


# --- units ----------------------------------------------------------------------------------


def skeleton_of_height(h: float) -> Skeleton:
    return Skeleton(
        names=("r", "a"),
        parents=np.array([-1, 0]),
        offsets=np.array([[0, 0, 0], [0, h, 0]]),
        channels=(("Xrotation",), ("Xrotation",)),
    )


@pytest.mark.parametrize(
    "extent, unit",
    [
        (1.75, "m"),
        (16.4, "dm"),
        (5.5, "dm"),
        (22.0, "dm"),
        (26.0, "cmu"),
        (44.0, "cmu"),
        (66.0, "in"),
        (170.0, "cm"),
        (1700.0, "mm"),
    ],
)
def test_detected_units(extent, unit):
    assert detect_length_unit(skeleton_of_height(extent))[0] == unit


def test_every_human_size_lands_in_range_when_a_unit_can_put_it_there():
    for unit, cm in UNITS.items():
        for height in (140.01, 155.0, 170.0, 185.0, 199.99):
            d = detect_length_unit_detail(skeleton_of_height(height / cm))
            assert d.name == unit and 140 <= d.height_cm <= 200 and d.confidence == "high", (unit, height, d)
            assert d.margin >= 1.0


def test_confidence_and_margin():
    sure = detect_length_unit_detail(skeleton_of_height(170.0))
    assert sure.confidence == "high" and sure.margin == pytest.approx(170 / (170 / np.sqrt(2.54)), rel=1e-9)
    child = detect_length_unit_detail(skeleton_of_height(23.0))  # between CMU units and decimetres
    assert child.name == "cmu" and child.confidence == "low" and child.margin < 1.02
    none = detect_length_unit_detail(skeleton_of_height(0.0))
    assert none.name == "unknown" and none.confidence == "none"
    assert set(sure.as_dict()) == {"unit", "cm_per_unit", "source", "confidence", "extent", "height_cm", "margin"}


def test_shared_files_keep_their_units(shared_data):
    expected = {
        "cmu": "cmu",
        "bandai_namco": "cm",
        "brekel": "cm",
        "cmu_daz_friendly": "cm",
        "cmu_3dsmax_friendly": "cmu",
        "pymo": "in",
    }
    for path in sorted(shared_data.rglob("*.bvh")):
        m = read(path)
        assert m.length_unit == expected[path.parent.name], path
        h = m.meta["length_unit_detection"]["height_cm"]
        # CMU subject 131's 3dsMax-friendly skeleton measures 137 cm: the only one below 140
        assert (135 if path.parent.name == "cmu_3dsmax_friendly" else 140) <= h <= 200, (path, h)
