"""Records stay JSON on every readable file: never-seen C3D markers, numbers past what can be measured.

A marker with no sample in any frame used to make every error NaN (and the JSON record a
``ValueError``); files whose derived numbers leave float64 (an infinite frame rate, an
infinite duration, positions of 1e308 m) gave a traceback from ``info --json`` and
``extract --json``. Now the first is measured over the markers seen, and the second is
refused at its line; a non-finite number that still reaches a record is written as null
with a one-line warning.
"""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest
from c3d_bytes import build_c3d

from keyposes.cli import main
from keyposes.outputs import NotFiniteWarning, dumps

from builders import TINY_BVH


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def _walk(n_frames=120, n_markers=5):
    t = np.linspace(0, 4, n_frames)
    return (
        np.stack(
            [np.stack([100 * np.sin(t + i), 50 * np.cos(2 * t + i), 10 * t + i], axis=1) for i in range(n_markers)],
            axis=1,
        )
        + 500
    )


def _numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)
    elif isinstance(obj, float):
        yield obj


@pytest.mark.parametrize("unseen", [[2], [0, 4]])
def test_never_seen_markers_leave_the_errors_finite_and_are_listed(tmp_path, capsys, unseen):
    pts = _walk()
    res = np.zeros(pts.shape[:2])
    res[:, unseen] = -1  # never seen
    res[10:20, 1] = -1  # a gap: still measured (filled)
    labels = ["A", "B", "C", "D", "E"]
    path = tmp_path / "clip.c3d"
    path.write_bytes(build_c3d(pts, residuals=res, labels=labels))
    code, out, err = run(capsys, "extract", path, "--json", "--method", "uniform", "--keys", "8")
    assert code == 0, err
    rec = json.loads(out)
    assert rec["markers_never_seen"] == [labels[i] for i in unseen]
    assert all(math.isfinite(x) for x in _numbers(rec["errors"]))
    assert rec["errors"]["position_max_joint"] not in rec["markers_never_seen"]
    assert re.sub(r"\.[XYZ]$", "", rec["errors"]["max_abs_channel"]) not in rec["markers_never_seen"]
    lines = [line for line in err.splitlines() if "never seen" in line]
    assert len(lines) == 1 and all(labels[i] in lines[0] for i in unseen), err

    # --out writes the same record
    code, _, err = run(capsys, "extract", path, "--method", "uniform", "--keys", "8", "--out", tmp_path / "out")
    assert code == 0, err
    assert (
        json.loads((tmp_path / "out" / "clip.keys.json").read_text())["markers_never_seen"] == rec["markers_never_seen"]
    )


def test_a_clip_with_every_marker_never_seen_is_one_error(tmp_path, capsys):
    pts = _walk(n_markers=2)
    path = tmp_path / "blind.c3d"
    path.write_bytes(build_c3d(pts, residuals=-np.ones(pts.shape[:2])))
    code, out, err = run(capsys, "extract", path, "--json")
    assert code == 1 and out == ""
    assert "no marker has a sample" in err and "Traceback" not in err and len(err.strip().splitlines()) <= 2


def _bvh(frame_time="0.0333333", *, position=None, offset=None, rotation=None):
    text = TINY_BVH
    head, sep, rest = text.partition("Frame Time:")
    motion = rest.split("\n", 1)[1]
    text = head + sep + " " + frame_time + "\n" + motion
    if position is not None or rotation is not None:  # the first motion line: Xposition, then Zrotation of the root
        lines = text.split("\n")
        i = next(k for k, line in enumerate(lines) if line.startswith("Frame Time")) + 1
        row = lines[i].split()
        row[0] = position if position is not None else row[0]
        row[3] = rotation if rotation is not None else row[3]
        lines[i] = " ".join(row)
        text = "\n".join(lines)
    if offset is not None:
        text = text.replace("OFFSET", "OFFSET " + offset + " ", 1).replace(offset + "  0 0 0", offset + " 0 0")
    return text


def _line_of(text: str, start: str) -> int:
    return next(i + 1 for i, line in enumerate(text.split("\n")) if line.strip().startswith(start))


@pytest.mark.parametrize(
    "case", ["tiny frame time", "huge frame time", "huge position", "huge offset", "huge rotation"]
)
@pytest.mark.parametrize("command", ["info", "extract"])
def test_numbers_that_cannot_be_measured_are_refused_at_their_line(tmp_path, capsys, case, command):
    text = {
        "tiny frame time": lambda: _bvh("1e-320"),
        "huge frame time": lambda: _bvh("1e308"),
        "huge position": lambda: _bvh(position="1e308"),
        "huge offset": lambda: _bvh(offset="1e300"),
        "huge rotation": lambda: _bvh(rotation="1e308"),
    }[case]()
    line = {
        "tiny frame time": _line_of(text, "Frame Time"),
        "huge frame time": _line_of(text, "Frame Time"),
        "huge position": _line_of(text, "Frame Time") + 1,
        "huge offset": _line_of(text, "OFFSET"),
        "huge rotation": _line_of(text, "Frame Time") + 1,
    }[case]
    path = tmp_path / "clip.bvh"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code, out, err = run(capsys, command, path, "--json")
    assert code == 1 and out == "", err
    assert err.startswith(f"keyposes: error: {path}:{line}: ") and len(err.strip().splitlines()) == 1, err


def test_asf_bone_longer_than_any_capture_is_refused_at_its_line(tmp_path, capsys):
    asf = tmp_path / "s.asf"
    asf.write_text(
        ":units\n length 0.45\n angle deg\n:root\n order TX TY TZ RX RY RZ\n axis XYZ\n"
        ":bonedata\nbegin\nname a\ndirection 1 0 0\nlength 1e300\nend\n"
        "begin\nname b\ndirection 0 1 0\nlength 1\nend\n:hierarchy\nbegin\nroot a\na b\nend\n"
    )
    amc = tmp_path / "s_01.amc"
    amc.write_text(":DEGREES\n1\nroot 0 0 0 0 0 0\n2\nroot 0 0 0 0 0 0\n")
    code, out, err = run(capsys, "info", amc, "--json")
    assert code == 1 and out == ""
    assert f"{asf}:8: 'a': direction * length" in err and len(err.strip().splitlines()) == 1, err


def test_c3d_rate_outside_the_measurable_range_is_refused(tmp_path, capsys):
    path = tmp_path / "slow.c3d"
    path.write_bytes(build_c3d(_walk(n_frames=10), rate=1e-30))
    code, out, err = run(capsys, "info", path, "--json")
    assert code == 1 and "point rate" in err and "byte offset" in err


def test_non_finite_numbers_are_written_as_null_with_one_warning():
    with pytest.warns(NotFiniteWarning, match=r"2 numbers not finite, written as null: fps, errors\.mae"):
        text = dumps({"fps": math.inf, "errors": {"mae": math.nan, "rmse": 1.5}, "keys": np.array([1, 2])})
    assert json.loads(text) == {"fps": None, "errors": {"mae": None, "rmse": 1.5}, "keys": [1, 2]}


def test_a_static_trial_of_one_frame_gives_a_record_with_the_default_method(tmp_path, capsys):
    # Gait labs record static calibration trials of one frame (BTKData PiG_Calibration-FlatFoot-One):
    # the default method embeds, which needs 5 frames; the one frame is its own key.
    path = tmp_path / "static.c3d"
    path.write_bytes(build_c3d(_walk(n_frames=1)))
    code, out, err = run(capsys, "extract", path, "--json")
    assert code == 0, err
    rec = json.loads(out)
    assert rec["keys"] == [0] and rec["n_frames"] == 1 and rec["errors"]["position_max_cm"] == 0.0


def test_a_clip_too_short_to_embed_keeps_every_frame_with_the_default_method(tmp_path, capsys):
    # ezc3d's FP_Type3.c3d holds 2 frames; t-SNE needs 5
    path = tmp_path / "short.c3d"
    path.write_bytes(build_c3d(_walk(n_frames=3)))
    code, out, err = run(capsys, "extract", path, "--json")
    assert code == 0, err
    assert json.loads(out)["keys"] == [0, 1, 2]
    code, _, err = run(capsys, "extract", path, "--json", "--keys", "2")  # a count asked for still needs an embedding
    assert code == 2 and "too few" in err
