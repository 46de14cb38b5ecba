"""C3D marker reading: the shared DEC file, files written by ezc3d or assembled byte by byte
(``tests/c3d_bytes.py``) to show each problem, property tests and a short fixed-seed fuzz."""

from __future__ import annotations

import importlib.util
import os
import struct
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
from c3d_bytes import build_c3d, param, real_bytes
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from keyposes.errors import FormatError
from keyposes.io import read, read_c3d
from keyposes.io._c3d_format import decode_floats
from keyposes.io.c3d import C3DFrameCountWarning, C3DWarning


def test_dec_file(shared_data):
    m = read(shared_data / "c3d" / "walkingOptiTrack.c3d")
    assert m.format == "c3d" and m.skeleton is None
    assert m.n_frames == 3361 and m.n_markers == 12 and m.values.shape == (3361, 36)
    assert m.fps == pytest.approx(160.0)
    assert (m.length_unit, m.cm_per_unit) == ("mm", 0.1)
    assert m.markers[0] == "Foot_Marker1"
    assert m.channel_names[:3] == ("Foot_Marker1.X", "Foot_Marker1.Y", "Foot_Marker1.Z")
    assert m.meta["processor"] == "DEC" and m.meta["storage"] == "scaled int16"
    nan = np.isnan(m.values).reshape(3361, 12, 3)
    assert (nan.all(axis=2) == nan.any(axis=2)).all()  # a marker is missing on all 3 axes or none
    per_marker = nan[:, :, 0].sum(axis=0)
    assert m.meta["gaps"] == dict(zip(m.markers, per_marker.tolist(), strict=True))
    assert m.meta["missing_total"] == per_marker.sum() > 0
    assert m.meta["longest_gap"]["Foot_Marker1"] <= m.meta["gaps"]["Foot_Marker1"]
    # First sample, decoded by hand from the file: int16 (129, 739, 196) times the DEC
    # float scale 0.14490029 mm.
    np.testing.assert_allclose(m.values[0, :3], np.array([129, 739, 196]) * 0.14490029215812683, rtol=1e-7)
    # Plausible walking markers: within a few metres, feet and knees below 1 m height.
    finite = m.values[np.isfinite(m.values)]
    assert np.abs(finite).max() < 5000


def write_intel_c3d(path, points, *, units="mm"):
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    c["data"]["points"] = points
    c.write(str(path))


def test_intel_float_file_with_missing_marker(tmp_path):
    n = 7
    pts = np.ones((4, 2, n))
    pts[0, 0] = np.arange(n) * 10.0
    pts[1, 1] = np.arange(n) + 0.25
    pts[:3, 1, 3] = np.nan  # ezc3d writes a residual of -1 here
    pts[:3, 0, 5] = 0.0  # an exporter's "unseen" (0, 0, 0)
    path = tmp_path / "intel.c3d"
    write_intel_c3d(path, pts, units="m")
    m = read_c3d(path)
    assert m.meta["processor"] == "Intel" and m.meta["storage"] == "float32"
    assert m.values.shape == (n, 6) and m.fps == pytest.approx(100.0)
    assert (m.length_unit, m.cm_per_unit) == ("m", 100.0)
    assert m.meta["gaps"] == {"A": 1, "B": 1} and m.meta["missing_total"] == 2
    assert np.isnan(m.values[3, 3:]).all() and np.isnan(m.values[5, :3]).all()
    np.testing.assert_array_equal(m.values[[0, 1, 2, 4, 6], 0], [0, 10, 20, 40, 60])
    assert m.values[2, 4] == 2.25


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda raw: b"", "512-byte"),
        (lambda raw: b"hello, not a c3d file\n" * 40, "0x50"),
        (lambda raw: bytes(range(256)) * 20, "0x50"),
        (lambda raw: raw[:1] + b"\x55" + raw[2:], "byte offset 1"),
        (lambda raw: raw[: 512 + 3] + b"\x07" + raw[512 + 4 :], "processor type"),
        (lambda raw: raw[:100000], "byte offset 100000: the file ends here, inside frame"),
    ],
    ids=["empty", "text", "garbage", "bad_key", "bad_processor", "truncated"],
)
def test_bad_files(shared_data, tmp_path, make, fragment):
    raw = (shared_data / "c3d" / "walkingOptiTrack.c3d").read_bytes()
    path = tmp_path / "bad.c3d"
    path.write_bytes(make(raw))
    with pytest.raises(FormatError) as exc:
        read(path)
    assert exc.value.path == str(path)
    assert fragment in exc.value.message


# --- files assembled byte by byte (tests/c3d_bytes.py), one per problem -----------------


def _points(n_frames=6, n_points=3, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2000, 2000, size=(n_frames, n_points, 3))


def _write(tmp_path, raw, name="clip.c3d"):
    path = tmp_path / name
    path.write_bytes(raw)
    return path


@pytest.mark.parametrize("processor", ["intel", "dec", "mips"])
@pytest.mark.parametrize("storage", ["float", "int"])
def test_every_processor_and_storage(tmp_path, processor, storage):
    pts = _points()
    res = np.zeros(pts.shape[:2])
    res[2, 1] = -1
    m = read_c3d(_write(tmp_path, build_c3d(pts, processor=processor, storage=storage, residuals=res)))
    assert m.meta["processor"] == {"intel": "Intel", "dec": "DEC", "mips": "MIPS"}[processor]
    assert m.meta["storage"] == ("float32" if storage == "float" else "scaled int16")
    expected = pts.astype(np.float32) if storage == "float" else np.rint(pts / 0.1) * np.float32(0.1)
    got = m.values.reshape(pts.shape)
    assert np.isnan(got[2, 1]).all() and m.meta["gaps"] == {"P0": 0, "P1": 1, "P2": 0}
    ok = ~np.isnan(got)
    np.testing.assert_array_equal(got[ok], expected[ok])


def test_big_endian_equals_its_intel_twin(tmp_path):
    pts = _points(20, 4, seed=3)
    twins = [
        read_c3d(_write(tmp_path, build_c3d(pts, processor=p, storage="int"), f"{p}.c3d")) for p in ("intel", "mips")
    ]
    np.testing.assert_array_equal(twins[0].values, twins[1].values)
    assert twins[0].markers == twins[1].markers and twins[0].fps == twins[1].fps


def test_dec_float_decoding_is_exact():
    x = np.array([1.0, -1.0, 0.5, 1234.5678, -1.7e38, 1.5e-38, 0.0, 0.14490029], dtype=np.float32)
    np.testing.assert_array_equal(decode_floats(real_bytes(x, "dec"), 85), x.astype(np.float64))
    # The VAX reserved operand (sign set, exponent 0) is not a number: decoded as NaN.
    assert np.isnan(decode_floats(b"\x00\x80\x00\x00", 85)[0])


@given(
    x=st.lists(
        st.floats(
            width=32,
            allow_nan=False,
            allow_infinity=False,
            allow_subnormal=False,
            min_value=-1.6999999760721821e38,
            max_value=1.6999999760721821e38,
        ),
        min_size=1,
        max_size=50,
    )
)
def test_dec_float_round_trip_property(x):
    # VAX F covers 2.9e-39..1.7e38: every normal IEEE float32 in that range decodes exactly.
    arr = np.asarray(x, dtype=np.float32)
    arr = arr[(arr == 0) | (np.abs(arr) >= 1.2e-38)]  # IEEE normals
    np.testing.assert_array_equal(decode_floats(real_bytes(arr, "dec"), 85), arr.astype(np.float64))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    n_frames=st.integers(1, 12),
    n_points=st.integers(1, 5),
    processor=st.sampled_from(["intel", "dec", "mips"]),
    storage=st.sampled_from(["float", "int"]),
    analog=st.integers(0, 6),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(tmp_path, n_frames, n_points, processor, storage, analog, seed):
    pts = _points(n_frames, n_points, seed)
    rng = np.random.default_rng(seed)
    res = np.where(rng.random((n_frames, n_points)) < 0.2, -1.0, 0.0)
    path = _write(tmp_path, build_c3d(pts, processor=processor, storage=storage, residuals=res, analog_words=analog))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "[^\n]*markers never seen", C3DWarning)  # a marker missing in every frame
        m = read_c3d(path)
    got = m.values.reshape(pts.shape)
    assert (np.isnan(got).all(axis=2) == (res < 0)).all()
    expected = pts.astype(np.float32) if storage == "float" else np.rint(pts / 0.1) * np.float32(0.1)
    np.testing.assert_array_equal(got[res >= 0], expected[res >= 0])


def test_header_frames_disagree_with_the_parameter(tmp_path):
    # c3d.org Dance.c3d: POINT:FRAMES 500, header 499, the file holds 499: read 499.
    pts = _points(9)
    m = read_c3d(_write(tmp_path, build_c3d(pts, frames_param=10)))
    assert m.n_frames == 9 and m.meta["frames_source"] == "header"
    assert m.meta["frames_declared"] == {"POINT:FRAMES": 10, "header": 9}
    # The parameter wins when the file holds what it says (ezc3d and the C3D guide).
    m = read_c3d(_write(tmp_path, build_c3d(pts, header_frames=30, frames_param=9)))
    assert m.n_frames == 9 and m.meta["frames_source"] == "POINT:FRAMES"
    # ... and reads only the frames it declares when the file holds more.
    m = read_c3d(_write(tmp_path, build_c3d(pts, header_frames=5, frames_param=5)))
    assert m.n_frames == 5
    np.testing.assert_array_equal(m.values, pts[:5].astype(np.float32).reshape(5, -1))


def test_optotrak_file_holds_fewer_frames_than_both_declare(tmp_path):
    # Optotrak.c3d (ezc3d-testFiles): header and POINT:FRAMES say 1149, the file ends after
    # frame 29, exactly on a frame boundary: read 29, with a warning.
    pts = _points(29, 2)
    path = _write(tmp_path, build_c3d(pts, header_frames=1149, frames_param=1149))
    with pytest.warns(C3DFrameCountWarning, match="ends after frame 29"):
        m = read_c3d(path)
    assert m.n_frames == 29 and m.meta["frames_source"] == "file length"


def test_cut_inside_a_frame_is_refused_unless_allowed(tmp_path):
    raw = build_c3d(_points(10, 2))
    path = _write(tmp_path, raw[:-5])
    with pytest.raises(FormatError) as exc:
        read_c3d(path)
    assert exc.value.path == str(path)
    assert f"byte offset {len(raw) - 5}: the file ends here, inside frame 10 of the 10" in exc.value.message
    with pytest.warns(C3DFrameCountWarning, match="inside the next"):
        m = read_c3d(path, allow_truncated=True)
    assert m.n_frames == 9


@pytest.mark.parametrize(
    "units, unit, cm, warns",
    [
        ("mm", "mm", 0.1, False),
        ("m", "m", 100.0, False),
        ("mete", "m", 100.0, True),
        ("millim", "mm", 0.1, True),
        ("meters", "m", 100.0, False),
        ("pixels", "unknown", 1.0, True),
        (None, "mm", 0.1, False),
    ],
)
def test_units(tmp_path, units, unit, cm, warns):
    # c3d.org sample15 FP1.C3D and FP2.C3D write POINT:UNITS "mete".
    path = _write(tmp_path, build_c3d(_points(), units=units))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = read_c3d(path)
    assert (m.length_unit, m.cm_per_unit) == (unit, cm)
    assert [issubclass(w.category, C3DWarning) for w in caught] == ([True] if warns else [])
    if warns:
        assert str(path) in str(caught[0].message) and "byte offset" in str(caught[0].message)
    assert read_c3d(path, length_unit="cm").cm_per_unit == 1.0  # an override needs no warning


def _patch(raw, offset, new):
    return raw[:offset] + new + raw[offset + len(new) :]


def test_huge_declared_sizes_allocate_nothing(tmp_path):
    # BTKData sample18 / sample22 sent ezc3d past 4.5 GB. Declared sizes here: 65535 points
    # and 65535 frames in a file of a few kB, and a parameter claiming 255^7 bytes.
    raw = build_c3d(_points(4, 2), used=0x7FFF, header_frames=0xFFFF, frames_param=-1)
    huge = param("HUGE", 1, 1.0, "intel")
    huge = huge[: 2 + 4 + 2] + bytes([4, 7]) + bytes([255] * 7) + b"\x00" * 8
    raw2 = build_c3d(_points(4, 2), extra_params=huge)
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match="cut off"):
            read_c3d(_write(tmp_path, raw))
        with pytest.warns(C3DWarning, match="run past the end of the parameter section"):
            m = read_c3d(_write(tmp_path, raw2, "huge_param.c3d"))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert m.n_frames == 4
    assert peak < 2_000_000  # bytes: the file and its frames, nothing the declarations claim


def _offset_of(raw, name: bytes) -> int:
    """Byte offset of a parameter's data (after its name, link, type, dims)."""
    at = raw.index(name, 512)
    n_dims = raw[at + len(name) + 3]
    return at + len(name) + 4 + n_dims


@pytest.mark.parametrize(
    "value, field",
    [
        (float("nan"), b"SCALE"),
        (float("inf"), b"SCALE"),
        (0.0, b"SCALE"),
        (float("nan"), b"RATE"),
        (float("-inf"), b"RATE"),
        (-100.0, b"RATE"),
    ],
)
def test_non_finite_scale_or_rate_refused(tmp_path, value, field):
    raw = build_c3d(_points())
    at = _offset_of(raw, field)
    path = _write(tmp_path, _patch(raw, at, struct.pack("<f", value)))
    with pytest.raises(FormatError) as exc:
        read_c3d(path)
    assert exc.value.path == str(path)
    assert exc.value.message.startswith(f"byte offset {at}:")


@pytest.mark.parametrize(
    "make",
    [
        lambda raw, at: _patch(raw, at, b"\xff\xff"),  # a record linking one byte backwards (sample18)
        lambda raw, at: _patch(raw, at, b"\xff\x7f"),  # linking past the end of the file
        lambda raw, at: _patch(raw, at, b"\x00\x00"),  # ending the section early
        lambda raw, at: _patch(raw, at + 2, b"\x07\x07"),  # an unknown type and 7 dimensions
        lambda raw, at: _patch(raw, at - 6, b"\x7f\x7f"),  # a name length of 127
    ],
    ids=["backwards", "past_end", "early_end", "bad_type", "long_name"],
)
def test_two_byte_patches_in_the_parameter_section(tmp_path, make):
    # Two-byte patches like these segfaulted ezc3d (issue 11). Each is a FormatError naming
    # the file and a byte offset, or a read with a warning naming them.
    raw = build_c3d(_points(5, 2))
    at = raw.index(b"LABELS", 512) + 6  # the link word of the LABELS record
    path = _write(tmp_path, make(raw, at))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            m = read_c3d(path)
        except FormatError as exc:
            assert exc.path == str(path)
            assert "byte offset" in exc.message
            return
    assert m.values.shape == (5, 6)
    assert all(str(path) in str(w.message) and "byte offset" in str(w.message) for w in caught)


def test_no_points_and_bad_data_start(tmp_path):
    raw = build_c3d(_points(), used=0)
    with pytest.raises(FormatError, match=r"byte offset \d+: the file holds no 3-D points"):
        read_c3d(_write(tmp_path, raw))
    bad = _patch(build_c3d(_points()), 16, b"\x01\x00")
    with pytest.raises(FormatError, match="byte offset 16: the frames start at block 1"):
        read_c3d(_write(tmp_path, bad))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_named_pipe_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.c3d"
    os.mkfifo(fifo)
    with pytest.raises(FormatError, match="not a regular file"):
        read_c3d(fifo)
    with pytest.raises(FormatError, match="is a directory"):
        read_c3d(tmp_path)


@pytest.mark.parametrize("processor", ["intel", "dec"])
def test_values_equal_ezc3d(tmp_path, processor):
    # ezc3d as the cross-check (it does not read MIPS): the same values, bit for bit.
    ezc3d = pytest.importorskip("ezc3d")
    pts = _points(15, 4, seed=7)
    for storage in ("float", "int"):
        path = _write(tmp_path, build_c3d(pts, processor=processor, storage=storage), f"{storage}.c3d")
        ours = read_c3d(path).values.reshape(15, 4, 3)
        theirs = np.transpose(np.asarray(ezc3d.c3d(str(path))["data"]["points"])[:3], (2, 1, 0))
        np.testing.assert_array_equal(ours, theirs)


def test_shared_file_equals_ezc3d(shared_data):
    ezc3d = pytest.importorskip("ezc3d")
    path = shared_data / "c3d" / "walkingOptiTrack.c3d"
    c = ezc3d.c3d(str(path))
    theirs = np.transpose(np.asarray(c["data"]["points"])[:3], (2, 1, 0))
    gone = np.asarray(c["data"]["meta_points"]["residuals"])[0].T < 0
    theirs = np.where((gone | (theirs == 0).all(axis=2))[:, :, None], np.nan, theirs)
    np.testing.assert_array_equal(read_c3d(path).values.reshape(theirs.shape), theirs)


@given(data=st.binary(min_size=0, max_size=3000))
@settings(max_examples=200, deadline=None)
def test_arbitrary_bytes_read_or_refused(data):
    # In-process: the decoder is Python and NumPy, nothing native to crash.
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"hyp_{os.getpid()}.c3d"
    path.write_bytes(b"\x02\x50" + data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = read_c3d(path)
        assert not np.isinf(m.values).any() and m.values.shape[1] == 3 * m.n_markers
    except FormatError as exc:
        assert exc.path == str(path) and "byte offset" in exc.message
    finally:
        path.unlink(missing_ok=True)


@given(offset=st.integers(0, 2000), patch=st.binary(min_size=1, max_size=4))
@settings(max_examples=300, deadline=None)
def test_patched_seed_read_or_refused(offset, patch):
    raw = build_c3d(_points(8, 3, seed=1), processor="dec", storage="int", analog_words=4)
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"hyp_patch_{os.getpid()}.c3d"
    path.write_bytes(_patch(raw, offset % len(raw), patch))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = read_c3d(path)
        assert not np.isinf(m.values).any()
    except FormatError as exc:
        assert exc.path == str(path) and "byte offset" in exc.message
    finally:
        path.unlink(missing_ok=True)


def test_fixed_seed_fuzz(tmp_path):
    # A short run of tools/fuzz_c3d.py (child processes with RLIMIT_AS and a time limit).
    spec = importlib.util.spec_from_file_location("fuzz_c3d", Path(__file__).parents[2] / "tools" / "fuzz_c3d.py")
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    seeds = [
        build_c3d(_points(12, 3, seed=s), processor=p, storage=k, analog_words=a)
        for s, (p, k, a) in enumerate(
            [("intel", "float", 0), ("dec", "int", 4), ("mips", "float", 2), ("dec", "float", 0), ("mips", "int", 0)]
        )
    ]
    # a generous per-case limit: a case that hangs is still caught, a loaded machine is not one
    result = fuzz.run(seeds, cases=300, seed=1234, workers=1, timeout=120, memory_mb=1024)
    counts = result["counts"]
    assert sum(counts.values()) == 300
    assert counts["read"] > 0 and counts["format_error"] > 0  # the mutations reach both outcomes
    assert {k: v for k, v in counts.items() if k not in ("read", "format_error")} == dict.fromkeys(
        ("other", "signal", "timeout", "memory"), 0
    ), result["failures"]
