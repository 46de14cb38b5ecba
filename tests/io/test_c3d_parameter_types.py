"""C3D counts of any storage type, repeated labels, signalling NaNs, and the reader size limits.

C3D lets any parameter be stored as a real (type 4), so a count can be NaN, an infinity, a
negative, a fraction or 1e30: each must come back as a ``FormatError`` naming the parameter
and its byte offset, never as ``ValueError``/``OverflowError``/``ZeroDivisionError``, and
never as a "clean" motion with no markers.
"""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
from c3d_bytes import build_c3d, real_bytes

from keyposes.errors import FormatError
from keyposes.io import read_c3d
from keyposes.io._text import MAX_JOINTS
from keyposes.io.c3d import MAX_MARKERS, _unique_labels

HOSTILE = [float("nan"), float("inf"), float("-inf"), -1.0, 1e30, 2.5, -0.5, 65536.0, 1e9]


def _points(n_frames=5, n_points=3):
    rng = np.random.default_rng(0)
    return rng.uniform(10, 500, size=(n_frames, n_points, 3))


def _write(tmp_path, raw, name="clip.c3d"):
    p = tmp_path / name
    p.write_bytes(raw)
    return p


@pytest.mark.parametrize("key", ["POINT:USED", "ANALOG:USED", "POINT:DATA_START", "POINT:FRAMES", "POINT:LONG_FRAMES"])
@pytest.mark.parametrize("value", HOSTILE)
def test_a_count_stored_as_a_hostile_real_is_refused_naming_the_parameter_and_offset(tmp_path, key, value):
    raw = bytearray(build_c3d(_points(), analog_words=2, numbers={key: value}))
    if key == "POINT:DATA_START":
        raw[16:18] = b"\0\0"  # the header's word 0: the parameter is the one read
    if key.endswith("FRAMES") and value in (65536.0, 1e9):
        # A whole count the file does not hold: the header's count is read, as for int16.
        assert read_c3d(_write(tmp_path, bytes(raw))).n_frames == 5
        return
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(FormatError) as err:
            read_c3d(_write(tmp_path, bytes(raw)))
    text = str(err.value)
    assert key in text and "byte offset" in text
    offset = int(text.split("byte offset ")[1].split(":")[0])
    assert 512 < offset < len(raw)  # the offset of the parameter's data, in the parameter section


@pytest.mark.parametrize("value", [-1.0, -1e30, 0.0])
def test_point_used_zero_or_negative_is_no_clip(tmp_path, value):
    with pytest.raises(FormatError, match="POINT:USED"):
        read_c3d(_write(tmp_path, build_c3d(_points(), numbers={"POINT:USED": value})))


def test_counts_stored_as_whole_reals_are_read_like_int16(tmp_path):
    pts = _points(n_frames=6, n_points=4)
    as_int = read_c3d(_write(tmp_path, build_c3d(pts, analog_words=3), "int.c3d"))
    data_start = struct.unpack("<H", build_c3d(pts, analog_words=3)[16:18])[0]
    raw = bytearray(
        build_c3d(
            pts,
            analog_words=3,
            numbers={"POINT:USED": 4.0, "ANALOG:USED": 1.0, "POINT:FRAMES": 6.0, "POINT:DATA_START": float(data_start)},
        )
    )
    raw[16:18] = b"\0\0"  # the header's word 0: POINT:DATA_START is read
    as_real = read_c3d(_write(tmp_path, bytes(raw), "real.c3d"))
    np.testing.assert_array_equal(as_real.values, as_int.values)
    assert as_real.markers == as_int.markers


def test_analog_rate_that_makes_the_frame_size_leave_every_bound_is_refused(tmp_path):
    raw = build_c3d(_points(), analog_words=2, numbers={"ANALOG:RATE": 3e38, "POINT:RATE": 1.0})
    with pytest.raises(FormatError, match="ANALOG:RATE"):
        read_c3d(_write(tmp_path, raw))


def test_repeated_labels_are_renamed_in_linear_time(monkeypatch):
    # 4,000 labels "A" took 7 s of CPU with the quadratic renaming; 20,000 now take a
    # fraction of that. Checked by counting the names tried, not by a clock.
    n = 20_000
    names = _unique_labels(["A"] * n + ["A_2"], n + 1)
    assert len(set(names)) == n + 1
    assert names[:3] == ["A", "A_2", "A_3"] and names[-1] == "A_2_2"

    tried = 0

    class Counting(set):
        def __contains__(self, item):
            nonlocal tried
            tried += 1
            return super().__contains__(item)

    import keyposes.io.c3d as c3d

    monkeypatch.setattr(c3d, "set", Counting, raising=False)  # the module's "seen" set counts look-ups
    c3d._unique_labels(["A"] * n, n)
    assert tried <= 3 * n  # the quadratic renaming tried n^2 / 2 names


def test_repeated_labels_in_a_file_get_unique_names(tmp_path):
    motion = read_c3d(_write(tmp_path, build_c3d(_points(n_points=5), labels=["A", "A", "A_2", "A", ""])))
    assert len(set(motion.markers)) == 5
    assert motion.markers[0] == "A"


def test_a_signalling_nan_in_float_storage_is_a_gap_without_a_warning(tmp_path):
    pts = _points(n_frames=4, n_points=2)
    raw = bytearray(build_c3d(pts))
    data_start = struct.unpack("<H", raw[16:18])[0]
    at = (data_start - 1) * 512 + 16 * 1 + 4  # frame 0, point 1, y
    raw[at : at + 4] = struct.pack("<I", 0x7FA00000)  # a signalling NaN
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        motion = read_c3d(_write(tmp_path, bytes(raw)))
    assert np.isnan(motion.values[0, 3:6]).all()
    assert motion.meta["gaps"]["P1"] == 1
    assert np.isfinite(np.delete(motion.values, [3, 4, 5], axis=1)).all()
    assert real_bytes([1.0], "intel") == struct.pack("<f", 1.0)


def test_point_used_above_the_marker_limit_is_refused(tmp_path):
    with pytest.raises(FormatError, match=f"POINT:USED is {MAX_MARKERS + 1}"):
        read_c3d(_write(tmp_path, build_c3d(_points(), numbers={"POINT:USED": float(MAX_MARKERS + 1)})))


def _wide_bvh(n_joints: int) -> str:
    parts = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition Zposition"]
    for i in range(n_joints - 1):
        parts += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation", "}"]
    parts += ["}", "MOTION", "Frames: 1", "Frame Time: 0.01", " ".join(["0"] * (3 + n_joints - 1))]
    return "\n".join(parts) + "\n"


def test_bvh_joints_past_the_limit_are_one_format_error_at_the_joint_line(tmp_path):
    from keyposes.io import read_bvh

    ok = tmp_path / "ok.bvh"
    ok.write_text(_wide_bvh(MAX_JOINTS))
    assert read_bvh(ok).skeleton.n_joints == MAX_JOINTS
    over = tmp_path / "over.bvh"
    over.write_text(_wide_bvh(MAX_JOINTS + 1))
    with pytest.raises(FormatError) as err:
        read_bvh(over)
    line = 6 + 5 * (MAX_JOINTS - 1)  # the JOINT line of the joint past the limit
    assert f"over.bvh:{line}:" in str(err.value) and f"at most {MAX_JOINTS}" in str(err.value)
    assert "\n" not in str(err.value)


def test_asf_bones_past_the_limit_are_one_format_error(tmp_path):
    from keyposes.io.asfamc import read_asf

    bones = "".join(f"begin\nname b{i}\ndirection 1 0 0\nlength 1\nend\n" for i in range(MAX_JOINTS + 1))
    hierarchy = "".join(f"root b{i}\n" for i in range(MAX_JOINTS + 1))
    asf = tmp_path / "many.asf"
    asf.write_text(
        ":units\n length 1\n angle deg\n:root\n order TX TY TZ RX RY RZ\n axis XYZ\n"
        f":bonedata\n{bones}:hierarchy\nbegin\n{hierarchy}end\n"
    )
    with pytest.raises(FormatError, match=f"more than {MAX_JOINTS} bones"):
        read_asf(asf)
