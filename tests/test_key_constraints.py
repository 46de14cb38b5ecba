"""Key constraints resolved on a clip: forced rows in file numbering, contact events, apexes,
hold ends, the least spacing, the foot drift as per-frame budgets; and their one-line refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from keyposes.clip import Clip
from keyposes.errors import FormatError, SettingsError
from keyposes.key_constraints import FrameBudget, KeyConstraints, keys_from_record, parse_frames, resolve

from builders import planted_skeleton, planted_walk


def _clip(start=5):
    P, truth, apex, hold = planted_walk()
    n = P.shape[0]
    sk = planted_skeleton()
    clip = Clip(
        channels=P.reshape(n, -1),
        rotation_columns=np.zeros(P[0].size, bool),
        positions=P,
        quaternions=None,
        joint_names=sk.names,
        fps=60.0,
        start=start,
        skeleton=sk,
    )
    return clip, truth, apex, hold


def test_forced_rows_in_file_numbering():
    clip, truth, apex, hold = _clip(start=5)
    r = resolve(KeyConstraints(force_keys=(5, 20, 40)), clip)
    assert r.forced.tolist() == [0, 15, 35, clip.n_frames - 1]
    with pytest.raises(SettingsError, match="forced key 4 is outside the file frames used"):
        resolve(KeyConstraints(force_keys=(4,)), clip)


def test_contact_apex_and_hold_keys():
    clip, truth, apex, hold = _clip()
    events = {x for k in range(4) for a, b in _runs(truth[:, k]) for x in (a, b)}
    r = resolve(KeyConstraints(contact_keys=True), clip)
    assert set(r.forced.tolist()) == events | {0, clip.n_frames - 1}
    r = resolve(KeyConstraints(apex_keys=True, hold_keys=True), clip)
    assert set(r.forced.tolist()) == {0, apex, *hold, clip.n_frames - 1}


def _runs(m):
    d = np.diff(np.concatenate([[0], m.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True))


def test_foot_drift_is_a_budget_on_each_contact_span():
    clip, truth, _, _ = _clip()
    r = resolve(KeyConstraints(foot_drift=0.5), clip)
    B = r.budget_matrix(clip.positions.shape[1], 2.0)
    feet = [2, 3, 5, 6]
    expect = np.full(B.shape, 2.0)
    for i, j in enumerate(feet):
        expect[truth[:, i], j] = 0.5
    np.testing.assert_array_equal(B, expect)
    # a frame budget given by hand (file frames) lowers the same matrix
    r = resolve(KeyConstraints(), clip, frame_budgets=[FrameBudget(("Hips",), 10, 12, 1.0)])
    B = r.budget_matrix(clip.positions.shape[1], 2.0)
    assert (B[5:8, 0] == 1.0).all() and (B[:5, 0] == 2.0).all() and (B[:, 1:] == 2.0).all()
    with pytest.raises(SettingsError, match="does not have: Tail"):
        resolve(KeyConstraints(), clip, frame_budgets=[FrameBudget(("Tail",), 10, 12, 1.0)])


def test_min_spacing_refuses_close_forced_keys():
    clip, *_ = _clip(start=0)
    with pytest.raises(SettingsError, match="forced keys 10 and 12 are closer than --min-spacing 5"):
        resolve(KeyConstraints(force_keys=(10, 12, 40), min_spacing=5), clip)


@pytest.mark.parametrize(
    "kw, flag",
    [
        ({"min_spacing": 0}, "--min-spacing"),
        ({"foot_drift": -1.0}, "--foot-drift"),
        ({"contact_speed": 0}, "--contact-speed"),
        ({"force_keys": (-3,)}, "file frame"),
        ({"hold_frames": 1}, "--hold-frames"),
    ],
)
def test_bad_values_name_the_option(kw, flag):
    with pytest.raises(SettingsError, match=flag):
        KeyConstraints(**kw)


def test_round_trip_and_parsing(tmp_path):
    k = KeyConstraints(force_keys=(240, 0, 120), contact_keys=True, foot_drift=0.5)
    assert k.force_keys == (0, 120, 240)
    assert KeyConstraints.from_dict(json.loads(json.dumps(k.to_dict()))) == k
    assert KeyConstraints().to_dict() == {} and KeyConstraints().is_default
    assert parse_frames("0, 120,240") == (0, 120, 240)
    with pytest.raises(SettingsError, match="--force-keys takes file frame numbers"):
        parse_frames("0,a")
    rec = tmp_path / "a.keys.json"
    rec.write_text(json.dumps({"keys": [1, 50, 343]}))
    assert keys_from_record(rec) == (1, 50, 343)
    bad = tmp_path / "b.keys.json"
    bad.write_text('{"keys": [1,\n 2,,]}')
    with pytest.raises(FormatError, match=r"b\.keys\.json:2: column 4"):
        keys_from_record(bad)
    (tmp_path / "c.json").write_text('{"n_keys": 3}')
    with pytest.raises(FormatError, match="not a keyposes record"):
        keys_from_record(tmp_path / "c.json")
