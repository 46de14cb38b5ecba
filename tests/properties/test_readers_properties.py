"""Property tests of the text readers: any input gives a valid Motion or a FormatError, nothing else.

Structured BVH files are generated whole (random hierarchies, channel layouts, numbers and
declared counts); when every token is valid the read must succeed and return the values
written. Mutated BVH and ASF/AMC files (text inserted, replaced or deleted anywhere) must be
read or refused with a FormatError that names the file. numpy RuntimeWarnings count as
failures; the readers' own warnings (truncated or surplus motion lines) are allowed.
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from keyposes.errors import FormatError
from keyposes.io import read
from keyposes.io._limits import MAX_ANGLE_DEG, MAX_LENGTH_CM
from keyposes.motion import Motion

from builders import TINY_AMC as AMC
from builders import TINY_ASF as ASF

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
CHANNELS = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
HOSTILE = [
    "1e309",
    "nan",
    "-inf",
    "٣",
    "１",
    "9_3",
    "9" * 400,
    "",
    "{",
    "}",
    "JOINT",
    "End Site",
    "MOTION",
    "\x00",
    "\u00a0",
    "ROOT",
    "OFFSET",
    "CHANNELS 2",
    "Frames: 1",
    "#",
    "é",
    "1e-400",
    "\r",
    "\n",
]

_TMP = Path(tempfile.mkdtemp(prefix="keyposes-prop-"))


def outcome(files: dict[str, bytes]):
    """Write the files, read them; return the Motion or the FormatError (anything else fails)."""
    paths = {}
    for suffix, data in files.items():
        p = _TMP / f"case{suffix}"
        p.write_bytes(data)
        paths[suffix] = p
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("error", RuntimeWarning)
        try:
            m = read(paths[".asf"], amc=paths[".amc"]) if ".asf" in paths else read(paths[".bvh"])
        except FormatError as exc:
            assert exc.path is not None and str(exc).startswith(exc.path)
            assert exc.line is not None or "file" in exc.message or "directory" in exc.message, str(exc)
            return exc
    assert isinstance(m, Motion)
    assert np.isfinite(m.values).all() and np.isfinite(m.skeleton.offsets).all()
    assert m.frame_time > 0 and np.isfinite(m.frame_time) and m.cm_per_unit > 0 and np.isfinite(m.cm_per_unit)
    return m


number = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.sampled_from(["0", "-0", "+1", ".5", "2.", "1e3", "-1.5E-2"]),
)
token = st.one_of(number, number, number, st.sampled_from(HOSTILE))


@st.composite
def bvh_file(draw):
    """(text, expected values or None): None when a hostile token or a wrong count was drawn."""
    n = draw(st.integers(1, 6))
    valid = True
    lines = ["HIERARCHY"]
    depth = 0
    n_channels = 0
    is_length: list[bool] = []  # per column: a position channel
    for j in range(n):
        if j > 0:
            close = draw(st.integers(0, depth - 1)) if depth > 1 else 0
            lines += ["}"] * close
            depth -= close
        lines.append(("ROOT" if j == 0 else "JOINT") + f" j{j}")
        lines.append("{")
        depth += 1
        off = [draw(token) for _ in range(3)]
        valid &= all(_is_number(t) and _length_ok(t) for t in off)
        lines.append("OFFSET " + " ".join(off))
        chans = draw(st.permutations(CHANNELS).flatmap(lambda p: st.integers(0, 6).map(lambda k: p[:k])))
        lines.append(f"CHANNELS {len(chans)} " + " ".join(chans))
        n_channels += len(chans)
        is_length += ["position" in c.lower() for c in chans]
        if draw(st.booleans()):
            lines += ["End Site", "{", "OFFSET 0 1 0", "}"]
    lines += ["}"] * depth
    n_frames = draw(st.integers(0, 4))
    declared = draw(st.sampled_from([n_frames, n_frames, n_frames + 1, max(0, n_frames - 1)]))
    lines += ["MOTION", f"Frames: {declared}", "Frame Time: " + draw(st.sampled_from(["0.0333", "0.008333", "1"]))]
    rows = []
    for _ in range(n_frames):
        row = [draw(token) for _ in range(n_channels)]
        valid &= all(
            _is_number(t) and (_length_ok(t) if length else abs(float(t)) <= MAX_ANGLE_DEG)
            for t, length in zip(row, is_length, strict=True)
        )
        rows.append(row)
        lines.append(" ".join(row))
    valid &= declared == n_frames and n_channels > 0
    expected = np.array([[float(t) for t in r] for r in rows]).reshape(n_frames, n_channels) if valid else None
    return "\n".join(lines) + "\n", expected


def _length_ok(t: str) -> bool:
    """Within the readers' length limit whatever unit is detected (at most 100 cm a unit);
    a length past it may be refused (``keyposes.io._limits``), so its file is not checked exactly."""
    return abs(float(t)) * 100 <= MAX_LENGTH_CM


def _is_number(t: str) -> bool:
    try:
        return t.isascii() and "_" not in t and np.isfinite(float(t))
    except ValueError:
        return False


@SETTINGS
@given(bvh_file())
def test_generated_bvh_is_read_exactly_or_refused(case):
    text, expected = case
    got = outcome({".bvh": text.encode("utf-8")})
    if expected is not None:
        assert isinstance(got, Motion), got
        np.testing.assert_array_equal(got.values, expected)


TINY_BVH = (Path(__file__).resolve().parents[2] / "tools" / "fuzz_readers.py").read_text()
TINY_BVH = TINY_BVH[TINY_BVH.index('TINY_BVH = """') + 14 :]
TINY_BVH = TINY_BVH[: TINY_BVH.index('"""')]


@st.composite
def mutated(draw, text: str):
    data = text
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(data)))
        kind = draw(st.sampled_from(["insert", "replace", "delete"]))
        piece = draw(st.one_of(st.sampled_from(HOSTILE), st.text(max_size=8)))
        if kind == "insert":
            data = data[:at] + piece + data[at:]
        elif kind == "replace":
            data = data[:at] + piece + data[at + len(piece) :]
        else:
            data = data[:at] + data[at + draw(st.integers(1, 20)) :]
    return data.encode("utf-8", "surrogatepass")


@SETTINGS
@given(mutated(TINY_BVH))
def test_mutated_bvh_is_read_or_refused(data):
    outcome({".bvh": data})


@SETTINGS
@given(mutated(ASF), st.just(AMC.encode()))
def test_mutated_asf_is_read_or_refused(asf, amc):
    outcome({".asf": asf, ".amc": amc})


@SETTINGS
@given(st.just(ASF.encode()), mutated(AMC))
def test_mutated_amc_is_read_or_refused(asf, amc):
    outcome({".asf": asf, ".amc": amc})


@SETTINGS
@given(st.lists(number, min_size=9, max_size=9), st.sampled_from([":DEGREES", ":RADIANS"]))
def test_any_finite_amc_numbers_are_read(values, header):
    v = values
    amc = f"{header}\n1\nroot {' '.join(v[:6])}\na {' '.join(v[6:9])}\n"
    got = outcome({".asf": ASF.encode(), ".amc": amc.encode()})
    # radians beyond 3e306 overflow in degrees and are refused by name, and so are root
    # translations past the length limit (this ASF: 2.54 / 0.45 cm a unit); all else reads
    too_long = any(abs(float(x)) * 2.54 / 0.45 > MAX_LENGTH_CM for x in v[:3])
    if too_long:
        assert isinstance(got, FormatError) and ("root translation" in str(got) or "overflows" in str(got)), got
    elif header == ":DEGREES" or all(abs(float(x)) < 1e300 for x in v[3:]):
        assert isinstance(got, Motion), got
        np.testing.assert_array_equal(got.values[0, :3], [float(x) for x in v[:3]])
