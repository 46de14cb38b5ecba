"""BVH reading and writing: every shared file, hand-made quirks, every bad-input case."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from conftest import shared_bvh_files

from keyposes.errors import FormatError, OutputError
from keyposes.io import TruncatedMotionWarning, read, read_bvh, write, write_bvh

from builders import TINY_BVH as TINY

# TINY: line 16 MOTION, 17 "Frames: 2", 18 "Frame Time", 19-20 motion.


def write_text(tmp_path, text, name="t.bvh", newline="\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def same_hierarchy(a, b):
    assert a.names == b.names
    assert a.channels == b.channels
    np.testing.assert_array_equal(a.parents, b.parents)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    assert len(a.end_sites) == len(b.end_sites)
    for (pa, oa), (pb, ob) in zip(a.end_sites, b.end_sites, strict=True):
        assert pa == pb
        np.testing.assert_array_equal(oa, ob)


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_round_trip_every_shared_file(shared_data, path, tmp_path):
    m = read(path)
    # The parse agrees with Python's float() on every token of the motion block.
    lines = path.read_text().splitlines()
    first = next(i for i, s in enumerate(lines) if s.strip().lower().startswith("frame time")) + 1
    expected = np.array([[float(t) for t in s.split()] for s in lines[first:] if s.strip()])
    np.testing.assert_array_equal(m.values, expected)
    out = write(m, tmp_path / "out.bvh")
    back = read(out)
    same_hierarchy(m.skeleton, back.skeleton)
    np.testing.assert_array_equal(back.values, m.values)
    assert back.frame_time == m.frame_time
    assert back.length_unit == m.length_unit and back.reference_frame == m.reference_frame
    assert "\n\tJOINT " in out.read_text()  # tab indentation


def test_shared_file_facts(shared_data):
    m = read(shared_data / "cmu" / "13_29.bvh")
    assert m.n_frames == 4593 and m.n_channels == 96 and m.skeleton.n_joints == 31
    assert m.frame_time == 0.0083333 and m.format == "bvh"
    assert m.values[0, :6].tolist() == [-0.0035, 15.8971, 2.2953, 0, 0, 0]
    daz = read(shared_data / "other" / "cmu_daz_friendly" / "10_01.bvh")
    assert daz.n_frames == 802 and daz.frame_time == 0.00833333 and daz.skeleton.n_joints == 43
    bandai = read(shared_data / "other" / "bandai_namco" / "dataset-1_walk_normal_001.bvh")
    assert all(len(c) == 6 for c in bandai.skeleton.channels)  # positions on child joints
    assert bandai.skeleton.names[0] == "joint_Root"


def test_bundled_sample(sample_bvh, tmp_path):
    m = read(sample_bvh)
    assert m.n_frames == 344 and m.n_channels == 96 and m.reference_frame == 0
    assert m.length_unit == "cmu"
    back = read(write_bvh(m, tmp_path / "s.bvh"))
    np.testing.assert_array_equal(back.values, m.values)


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_line_endings(tmp_path, newline):
    m = read_bvh(write_text(tmp_path, TINY, newline=newline))
    assert m.values.shape == (2, 9)
    assert m.values[1, 8] == 9.5
    assert m.skeleton.end_sites[0][0] == 1


def test_mixed_endings_tabs_comments_exponents(tmp_path):
    text = TINY.replace("Frames: 2", "Frames:\t2").replace("Frame Time: 0.0333333", "Frame Time:\t3.33333E-2")
    text = text.replace("HIERARCHY\n", "# exported by hand\nHIERARCHY\n")
    text = text.replace("1 2 3 4 5 6 7 8 9", "1e0\t2.0E+00 +3 .4e1 5. -6e-0 7 8 9 # trailing note")
    text = text.replace("    OFFSET 0 10 0", "\t\tOFFSET 0 1.0e1 -0")
    path = tmp_path / "mixed.bvh"
    lines = text.split("\n")
    # Alternate CRLF and LF, as the cgspeed Daz/3dsMax files do.
    path.write_bytes("".join(s + ("\r\n" if i % 2 else "\n") for i, s in enumerate(lines[:-1])).encode())
    m = read_bvh(path)
    assert m.frame_time == 3.33333e-2
    assert m.values[0].tolist() == [1, 2, 3, 4, 5, -6, 7, 8, 9]
    assert m.skeleton.offsets[1].tolist() == [0, 10, 0]


def test_position_channels_on_children_and_orders(tmp_path):
    text = TINY.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 6 Yrotation Xposition Xrotation Yposition Zposition Zrotation",
    )
    text = text.replace("7 8 9\n", "7 8 9 10 11 12\n").replace("9.5\n", "9.5 10.5 11.5 12.5\n")
    m = read_bvh(write_text(tmp_path, text))
    assert m.skeleton.channels[1] == ("Yrotation", "Xposition", "Xrotation", "Yposition", "Zposition", "Zrotation")
    assert m.skeleton.rotation_order(1) == "YXZ" and m.skeleton.rotation_order(0) == "ZYX"
    assert m.values.shape == (2, 12)
    assert m.channel_names[6] == "Spine.Yrotation"


def line_of(exc_info):
    return exc_info.value.line


BAD = {
    # name: (transform of TINY, expected line, text expected in the message)
    "unbalanced_missing": (lambda t: t.replace("    }\n  }\n}\n", "    }\n  }\n"), 15, "'}'"),
    "unbalanced_extra": (lambda t: t.replace("}\nMOTION", "}\n}\nMOTION"), 16, "unbalanced"),
    "unknown_channel": (
        lambda t: t.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation"),
        9,
        "Wrotation",
    ),
    "count_mismatch": (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), 9, "declares 4"),
    "wrong_value_count": (
        lambda t: t.replace("1.5 2.5 3.5 4.5 5.5 6.5 7.5 8.5 9.5\n", "1.5 2.5 3.5 4.5 5.5 6.5 7.5 8.5 9.5 10\n"),
        20,
        "expected 9 values",
    ),
    "non_numeric": (lambda t: t.replace("1 2 3 4 5 6 7 8 9", "1 2 3 4 x5 6 7 8 9"), 19, "'x5'"),
    "nan": (lambda t: t.replace("1.5 2.5 3.5", "1.5 nan 3.5"), 20, "'nan'"),
    "inf": (lambda t: t.replace("1 2 3 4", "1 2 -inf 4"), 19, "'-inf'"),
    "truncated": (lambda t: t.replace("Frames: 2", "Frames: 3"), 20, "declares 3"),
    "huge_declared": (lambda t: t.replace("Frames: 2", "Frames: 1000000000000"), 20, "1000000000000"),
    "no_motion": (lambda t: t[: t.index("MOTION")], 15, "ROOT or MOTION"),
    "no_frame_time": (lambda t: t.replace("Frame Time: 0.0333333\n", ""), 18, "Frame Time"),
    "zero_frame_time": (lambda t: t.replace("0.0333333", "0"), 18, "positive"),
    "negative_frame_time": (lambda t: t.replace("0.0333333", "-0.1"), 18, "positive"),
    "bad_frames": (lambda t: t.replace("Frames: 2", "Frames: two"), 17, "whole number"),
    "no_hierarchy": (lambda t: t.replace("HIERARCHY", "HIERARCH"), 1, "HIERARCHY"),
    "bad_offset": (lambda t: t.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), 8, "'ten'"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_names_file_and_line(tmp_path, case):
    transform, line, fragment = BAD[case]
    path = write_text(tmp_path, transform(TINY))
    with pytest.raises(FormatError) as exc:
        read_bvh(path)
    assert exc.value.path == str(path)
    assert line_of(exc) == line, str(exc.value)
    assert fragment in exc.value.message
    assert str(exc.value).startswith(f"{path}:{line}: ")


def test_bad_line_number_with_crlf_and_comments(tmp_path):
    text = TINY.replace("MOTION\n", "# note\nMOTION\n").replace("1.5 2.5", "1.5 zz")
    with pytest.raises(FormatError) as exc:
        read_bvh(write_text(tmp_path, text, newline="\r\n"))
    assert exc.value.line == 21


def test_empty_and_binary(tmp_path):
    for name, data, line in [
        ("empty.bvh", b"", 1),
        ("blank.bvh", b"\n \n", 1),
        ("nul.bvh", b"HIERARCHY\nROOT \x00\x01\x02", 2),
        ("latin.bvh", b"HIERARCHY\n\nROOT H\xff\xfe", 3),
    ]:
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(FormatError) as exc:
            read(path)
        assert exc.value.line == line and exc.value.path == str(path)


def test_truncated_allowed_warns_and_reads(tmp_path):
    text = TINY.replace("Frames: 2", "Frames: 1000000000000")
    with pytest.warns(TruncatedMotionWarning, match="1000000000000"):
        m = read_bvh(write_text(tmp_path, text), allow_truncated=True)
    assert m.values.shape == (2, 9)
    # A last line cut mid-way is dropped, not an error, when truncation is allowed.
    cut = TINY.replace("Frames: 2", "Frames: 5").replace("7.5 8.5 9.5\n", "")
    path = write_text(tmp_path, cut, name="cut.bvh")
    with pytest.raises(FormatError, match="cut off") as exc:
        read_bvh(path)
    assert exc.value.line == 20
    with pytest.warns(TruncatedMotionWarning):
        m = read_bvh(path, allow_truncated=True)
    assert m.values.shape == (1, 9)


def test_unknown_suffix_and_length_unit_override(tmp_path):
    with pytest.raises(FormatError, match="unknown file type"):
        read(tmp_path / "x.xyz")
    path = write_text(tmp_path, TINY)
    assert read(path, length_unit="m").cm_per_unit == 100.0
    m = read(path, length_unit=2.54)
    assert (m.length_unit, m.cm_per_unit) == ("in", 2.54)
    with pytest.raises(ValueError, match="unknown length unit"):
        read(path, length_unit="furlong")


def test_amc_without_asf_says_what_is_missing(tmp_path):
    amc = tmp_path / "07_03.amc"
    amc.write_text(":FULLY-SPECIFIED\n")
    with pytest.raises(FormatError, match="07.asf"):
        read(amc)
    with pytest.raises(FormatError, match="amc="):
        read(tmp_path / "07.asf")


def test_write_refuses_the_input_and_is_atomic(tmp_path, monkeypatch):
    src = write_text(tmp_path, TINY)
    before = src.read_bytes()
    m = read(src)
    with pytest.raises(OutputError, match="refusing to overwrite"):
        write(m, src)
    link = tmp_path / "link.bvh"
    os.symlink(src, link)
    with pytest.raises(OutputError, match="refusing"):
        write(m, link)
    assert src.read_bytes() == before

    target = tmp_path / "out.bvh"
    target.write_text("old contents")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write(m, target)
    monkeypatch.undo()
    assert target.read_text() == "old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.bvh", "out.bvh", "t.bvh"]  # no temp left
    with pytest.raises(ValueError, match="not finite"):
        write(m.replace(values=np.full_like(m.values, np.nan)), target)
    with pytest.raises(OutputError, match="only write BVH"):
        write(m, tmp_path / "out.c3d")
    assert target.read_text() == "old contents"


def test_write_values_exactly_and_briefly(tmp_path):
    m = read(write_text(tmp_path, TINY))
    values = np.array([[0.1 + 0.2, -0.0, 1e-300, 123456789.123, 5e20, -21, 0, 2.0 / 3, 1.5]] * 2)
    out = write(m.replace(values=values, source=None), tmp_path / "v.bvh")
    back = read(out)
    np.testing.assert_array_equal(back.values, values)
    assert np.signbit(back.values[0, 1])
    assert out.read_text().splitlines()[-1].split()[5:7] == ["-21", "0"]


def test_no_warning_on_good_files(sample_bvh):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read(sample_bvh)
