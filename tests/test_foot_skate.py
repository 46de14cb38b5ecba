"""The skate measures: PhysDiff's skate and the stance drift on known slides, GMD's skating
ratio on a hand-worked case (its 5-frame mean included), and the fields of the record."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes as kp
from keyposes.contacts import detect_contacts
from keyposes.foot_skate import skate_cm, skate_errors, skating_ratio, stance_drift_max_cm

from builders import PLANTED_NAMES as NAMES
from builders import planted_skeleton as _skeleton
from builders import planted_walk as synthetic_walk


def test_the_original_does_not_skate_against_itself():
    P, _, _, _ = synthetic_walk()
    c = detect_contacts(P, NAMES, _skeleton(), 60.0)
    e = skate_errors(c, P, P, 60.0)
    assert e["skate_cm"] == 0.0 and e["stance_drift_max_cm"] == 0.0
    assert e["skating_ratio"] == e["skating_ratio_original"] == 0.0


def test_a_known_slide():
    P, truth, _, _ = synthetic_walk()
    c = detect_contacts(P, NAMES, _skeleton(), 60.0)
    R = P.copy()
    # the left toe slides 0.1 cm per frame along x (and 0.3 cm per frame along the up axis,
    # which the skate does not count) over the whole clip
    n = len(P)
    R[:, 3, 0] += 0.1 * np.arange(n)
    R[:, 3, 1] += 0.3 * np.arange(n)
    pairs = truth[:-1] & truth[1:]
    expect = 0.1 * pairs[:, 1].sum() / pairs.sum()  # only the left toe's pairs move
    assert skate_cm(c, R) == pytest.approx(expect)
    last = np.flatnonzero(truth[:, 1])[-1]
    assert stance_drift_max_cm(c, P, R) == pytest.approx(np.hypot(0.1, 0.3) * last)


def _feet_clip(speed_m_s, fps=100.0, n=21):
    """Two toes (no ankles) 1 cm above a floor at 0; toe 0 moves at ``speed_m_s`` over the
    frame pairs 5..14, else still."""
    names = ("Hips", "LeftToe", "RightToe")
    P = np.zeros((n, 3, 3))
    P[:, 0, 1] = 90.0
    P[:, 1:, 1] = 1.0
    step = speed_m_s * 100.0 / fps
    x = np.concatenate([[0.0], np.cumsum([step if 5 <= t <= 14 else 0.0 for t in range(n - 1)])])
    P[:, 1, 0] = x
    c = detect_contacts(P, names, None, fps, floor_cm=0.0)
    return c, P


def test_skating_ratio_by_hand():
    c, P = _feet_clip(1.0)
    assert c.names == ("LeftToe", "RightToe") and list(c.clearance_cm) == [0.0, 0.0]
    # 10 of the 20 pairs move at 1 m/s; their 5-frame means (zero padded) are >= 0.6 m/s
    assert skating_ratio(c, P, 100.0) == pytest.approx(10 / 20)
    c, P = _feet_clip(0.6)
    # at 0.6 m/s the mean over 5 pairs falls to 0.36 and 0.48 at the first two and the last
    # two moving pairs: only the 6 middle ones count
    assert skating_ratio(c, P, 100.0) == pytest.approx(6 / 20)
    P_high = P.copy()
    P_high[:, 1:, 1] = 6.0  # over 5 cm: no contact, no skating
    assert skating_ratio(c, P_high, 100.0) == 0.0


def test_errors_in_the_record(sample_motion):
    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=12)))
    e = ex.result.errors
    assert e.skate_cm > 0 and e.stance_drift_max_cm > 0
    assert 0 <= e.skating_ratio_original <= 1 and 0 <= e.skating_ratio <= 1
    rec = ex.result.to_json()
    assert set(rec["errors"]) >= {"skate_cm", "stance_drift_max_cm", "skating_ratio", "skating_ratio_original"}
    assert kp.Result.from_json(rec) == ex.result
    # every key a frame: the rebuild is the original, nothing skates
    every = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(key_rate=1.0))).result.errors
    assert every.skate_cm == pytest.approx(skate_cm_original(ex), abs=1e-9)
    assert every.stance_drift_max_cm == pytest.approx(0.0, abs=1e-9)
    assert every.skating_ratio == every.skating_ratio_original


def skate_cm_original(ex):
    from keyposes.contacts import clip_contacts

    return skate_cm(clip_contacts(ex.clip), ex.clip.positions)


def test_a_clip_without_feet_has_null_skate():
    from builders import marker_extraction

    ex = marker_extraction()
    c = detect_contacts(ex.positions, ex.joint_names, None, ex.fps)
    if c.has_feet:
        pytest.skip("the marker builder names a foot")
    e = skate_errors(c, ex.positions, ex.rebuilt_positions, ex.fps)
    assert e == dict.fromkeys(e)
