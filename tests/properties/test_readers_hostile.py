"""The readers on hostile input (issue 11): a Motion or a FormatError naming file and line, nothing else.

Each case here broke the old readers (RecursionError, bare ValueError, accepted non-finite or
non-ASCII numbers, a blocked read on a named pipe, errors without a line number).
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from keyposes.errors import FormatError
from keyposes.io import ExtraMotionWarning, read, write_bvh
from keyposes.io._text import MAX_DEPTH, parse_float, parse_int
from keyposes.io.asfamc import read_asfamc

from builders import TINY_AMC as AMC
from builders import TINY_ASF as ASF
from builders import TINY_BVH as TINY

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))


def bvh(tmp_path, text, name="t.bvh"):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def asfamc(tmp_path, asf=ASF, amc=AMC):
    pa, pm = tmp_path / "t.asf", tmp_path / "t.amc"
    pa.write_bytes(asf.encode("utf-8"))
    pm.write_bytes(amc.encode("utf-8"))
    return pa, pm


def refused(path_or_call, line, fragment=""):
    """The FormatError raised, after checking it names a line (and the text fragment)."""
    with pytest.raises(FormatError) as info:
        path_or_call() if callable(path_or_call) else read(path_or_call)
    err = info.value
    assert err.line == line, str(err)
    assert fragment in err.message, str(err)
    return err


# --- the shared number parsers -----------------------------------------------------------


@pytest.mark.parametrize(
    "token", ["1e309", "-1e309", "nan", "inf", "-Infinity", "9_37216", "٣", "１", "1,5", "", "0x10", "1e", "+"]
)
def test_parse_float_refuses(token):
    assert parse_float(token) is None


@pytest.mark.parametrize(
    "token, value", [("-1", -1.0), ("+.5", 0.5), ("2.", 2.0), ("1e-3", 1e-3), ("1E+2", 100.0), ("1e-400", 0.0)]
)
def test_parse_float_accepts(token, value):
    assert parse_float(token) == value


def test_parse_int_is_ascii_and_bounded():
    assert parse_int("42") == 42 and parse_int("+7") == 7 and parse_int("-3", signed=True) == -3
    for bad in ["٤٠", "４", "²", "1_0", "-3", "", "+", "9" * 19, "9" * 5000]:
        assert parse_int(bad) is None, bad


# --- BVH ------------------------------------------------------------------------------------


def nested(depth: int) -> str:
    head = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n"
    body = "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" for i in range(depth))
    return head + body + "}\n" * (depth + 1) + "MOTION\nFrames: 1\nFrame Time: 0.1\n" + "0 " * (depth + 1) + "\n"


def test_deep_bvh_nesting_is_a_format_error_not_a_recursion_error(tmp_path):
    m = read(bvh(tmp_path, nested(MAX_DEPTH), "ok.bvh"))
    assert m.skeleton.n_joints == MAX_DEPTH + 1
    # written back and read again: the writer is iterative too
    again = read(write_bvh(m, tmp_path / "again.bvh"))
    assert again.skeleton.names == m.skeleton.names
    # one level more, and 1000 levels (the old reader's RecursionError at ~990)
    refused(bvh(tmp_path, nested(MAX_DEPTH + 1), "deep.bvh"), 6 + 4 * MAX_DEPTH, "at most 256")
    refused(bvh(tmp_path, nested(1000), "deeper.bvh"), 6 + 4 * MAX_DEPTH, "nested")


@pytest.mark.parametrize(
    "old, new, line, fragment",
    [
        ("Frames: 2", "Frames: " + "9" * 5000, 17, "whole number"),
        ("CHANNELS 3 Zrotation", "CHANNELS " + "3" * 5000 + " Zrotation", 9, "channel count"),
        ("CHANNELS 3 Zrotation", "CHANNELS ٣ Zrotation", 9, "channel count"),
        ("Frames: 2", "Frames: ٢", 17, "whole number"),
        ("Frames: 2", "Frames: ２", 17, "whole number"),
        ("Frames: 2", "Frames: 2_0", 17, "whole number"),
        ("1 2 3 4", "1 2 3 ４", 19, "'４'"),
        ("1 2 3 4", "1 2 3 ٤", 19, "'٤'"),
        ("1.5 2.5", "1.5 2_5", 20, "'2_5'"),
        ("1.5 2.5", "1.5 1e309", 20, "'1e309'"),
        ("1 2 3 4", "1 -1e309 3 4", 19, "'-1e309'"),
        ("1 2 3 4", "1 infinity 3 4", 19, "'infinity'"),
        ("OFFSET 0 10 0", "OFFSET 0 1e309 0", 8, "'1e309'"),
        ("OFFSET 0 10 0", "OFFSET 0 nan 0", 8, "'nan'"),
        ("OFFSET 0 5 0", "OFFSET 0 ٥ 0", 12, "'٥'"),
        ("Frame Time: 0.0333333", "Frame Time: 1e309", 18, "finite"),
        ("Frame Time: 0.0333333", "Frame Time: nan", 18, "finite"),
    ],
)
def test_bvh_numbers_are_finite_ascii_decimals(tmp_path, old, new, line, fragment):
    assert old in TINY
    refused(bvh(tmp_path, TINY.replace(old, new, 1)), line, fragment)


def test_named_pipe_and_directory_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    outcome: list = []

    def attempt():
        try:
            read(fifo)
        except FormatError as exc:
            outcome.append(exc)

    t = threading.Thread(target=attempt, daemon=True)
    t.start()
    t.join(10)
    if t.is_alive():  # the old reader blocks in open(); give it a writer so the thread ends
        with open(fifo, "wb"):
            pass
        t.join(10)
        pytest.fail("reading a named pipe blocked")
    assert outcome and "named pipe" in outcome[0].message
    for name in ("dir.bvh", "dir.c3d", "dir.amc"):
        (tmp_path / name).mkdir()
    with pytest.raises(FormatError, match="is a directory"):
        read(tmp_path / "dir.bvh")
    with pytest.raises(FormatError, match="is a directory"):
        read(tmp_path / "dir.c3d")
    pa, _ = asfamc(tmp_path)
    with pytest.raises(FormatError, match="is a directory"):
        read(pa, amc=tmp_path / "dir.amc")
    c3d_fifo = tmp_path / "pipe.c3d"
    os.mkfifo(c3d_fifo)
    with pytest.raises(FormatError, match="named pipe"):
        read(c3d_fifo)


def test_extra_motion_lines_read_the_declared_frames_and_warn(tmp_path):
    # assimp's Boxing_Toes.bvh: Frames: 3069 over 3070 lines. Here: Frames: 1 over 2 lines.
    path = bvh(tmp_path, TINY.replace("Frames: 2", "Frames: 1"))
    with pytest.warns(ExtraMotionWarning, match=r"t\.bvh:20: 'Frames:' declares 1 frames but 1 more motion line"):
        m = read(path)
    np.testing.assert_array_equal(m.values, [[1, 2, 3, 4, 5, 6, 7, 8, 9]])
    # what follows the declared frames is not read, even when it is not numbers
    junk = TINY.replace("Frames: 2", "Frames: 1").replace("1.5 2.5 3.5", "x y")
    with pytest.warns(ExtraMotionWarning, match="1 more"):
        assert read(bvh(tmp_path, junk, "junk.bvh")).n_frames == 1
    # the surplus of a file read in the fast path is counted too
    many = TINY.replace("Frames: 2", "Frames: 0")
    with pytest.warns(ExtraMotionWarning, match="2 more motion lines follow"):
        assert read(bvh(tmp_path, many, "many.bvh")).n_frames == 0


# --- ASF/AMC --------------------------------------------------------------------------------


def chain_asf(n: int) -> str:
    bones = "".join(
        f"  begin\n     name b{i}\n     direction 0 1 0\n     length 1\n     axis 0 0 0 XYZ\n  end\n" for i in range(n)
    )
    hierarchy = "    root b0\n" + "".join(f"    b{i} b{i + 1}\n" for i in range(n - 1))
    return (
        ":units\n  length 0.45\n:root\n   order TX TY TZ RX RY RZ\n   axis XYZ\n   position 0 0 0\n"
        "   orientation 0 0 0\n:bonedata\n" + bones + ":hierarchy\n  begin\n" + hierarchy + "  end\n"
    )


def test_long_asf_bone_chain_is_a_format_error_not_a_recursion_error(tmp_path):
    amc = ":DEGREES\n1\nroot 0 0 0 0 0 0\n"
    ok = read_asfamc(*asfamc(tmp_path, chain_asf(MAX_DEPTH), amc))
    assert ok.skeleton.n_joints == MAX_DEPTH + 1
    read(write_bvh(ok, tmp_path / "chain.bvh"))  # every ASF skeleton read can be written and read as BVH
    pa, pm = asfamc(tmp_path, chain_asf(5000), amc)
    # the line of "b255 b256" in :hierarchy: b256 is the first bone deeper than MAX_DEPTH
    err = refused(lambda: read_asfamc(pa, pm), 12 + 6 * 5000 + MAX_DEPTH - 1, "at most 256")
    assert "b256" in err.message


@pytest.mark.parametrize(
    "which, old, new, line, fragment",
    [
        ("asf", "length 0.45", "length inf", 5, "'inf'"),
        ("asf", "length 0.45", "length nan", 5, "'nan'"),
        ("asf", "length 0.45", "length 1e309", 5, "'1e309'"),
        ("asf", "length 0.45", "length 0", 5, "positive"),
        ("asf", "length 0.45", "length 1e-320", 5, "positive"),
        ("asf", "length 0.45", "length ٠.٤٥", 5, "'٠.٤٥'"),
        ("asf", "direction 1 0 0", "direction nan 0 0", 16, "'nan'"),
        ("asf", "direction 1 0 0", "direction 1_0 0 0", 16, "'1_0'"),
        ("asf", "     length 2", "     length 1e309", 17, "'1e309'"),
        ("asf", "direction 1 0 0\n     length 2", "direction 1e200 0 0\n     length 1e200", 13, "overflows"),
        ("asf", "angle deg", "angle furlongs", 6, "angle"),
        ("asf", ":hierarchy", ":hierarchy_gone", 24, "missing :hierarchy"),
        ("asf", ":root", ":rooted", 24, "missing :root"),
        ("amc", "a 90 0 0", "a 9_37216 0 0", 5, "'9_37216'"),
        ("amc", "a 90 0 0", "a nan 0 0", 5, "'nan'"),
        ("amc", "a 90 0 0", "a 1e309 0 0", 5, "'1e309'"),
        ("amc", "a 90 0 0", "a ٩٠ 0 0", 5, "'٩٠'"),
        ("amc", "root 1 2 3 0 0 0", "root inf 2 3 0 0 0", 4, "'inf'"),
        ("amc", "\n2\n", "\n²\n", 6, "'²'"),
        ("amc", "\n2\n", "\n" + "2" * 5000 + "\n", 6, "not in the skeleton"),
        ("amc", "\n2\n", "\n٢\n", 6, "'٢'"),
    ],
)
def test_asfamc_numbers_are_finite_ascii_decimals_with_lines(tmp_path, which, old, new, line, fragment):
    asf, amc = ASF, AMC
    if which == "asf":
        assert old in asf
        asf = asf.replace(old, new, 1)
    else:
        assert old in amc
        amc = amc.replace(old, new, 1)
    pa, pm = asfamc(tmp_path, asf, amc)
    refused(lambda: read_asfamc(pa, pm), line, fragment)


def test_radians_that_overflow_in_degrees_name_their_frame(tmp_path):
    pa, pm = asfamc(tmp_path, amc=AMC.replace(":DEGREES", ":RADIANS").replace("a 0 10 20", "a 1e307 0 0"))
    refused(lambda: read_asfamc(pa, pm), 6, "frame 2")


def test_amc_without_frames_names_its_last_line(tmp_path):
    pa, pm = asfamc(tmp_path, amc=":FULLY-SPECIFIED\n:DEGREES\n\n")
    refused(lambda: read_asfamc(pa, pm), 3, "without a frame")


def test_asf_units_are_in_meta(tmp_path):
    m = read_asfamc(*asfamc(tmp_path))
    d = m.meta["length_unit_detection"]
    assert d["unit"] == "cmu" and d["source"] == "stated" and d["confidence"] == "high"
    assert d["height_cm"] == pytest.approx(2 * 2.54 / 0.45)


# --- the fuzz harness, a short fixed-seed run --------------------------------------------------


def test_fuzz_short_run_finds_only_clean_reads_and_format_errors():
    # Both generators, every format; the seeds come from the checkout itself (the bundled
    # clip, hand-made files, C3D files the fuzzer's writer builds), so a fresh clone without
    # ../shared runs every case too.
    import fuzz_readers

    summary = fuzz_readers.run(
        ["bvh", "asfamc", "c3d"],
        cases=300,
        seed=11,
        jobs=2,
        timeout=120,
        memory_mb=2048,
        generators=("mutation", "structure"),
    )
    for name in ("bvh", "asfamc", "c3d", "bvh:structure", "asfamc:structure", "c3d:structure"):
        s = summary[name]
        assert s["cases"] == 300 and s["clean"] + s["format_error"] == 300, (name, s)
        assert s["clean"] > 0 and s["format_error"] > 0
