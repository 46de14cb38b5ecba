"""Foot contacts: exact on a synthetic clip with known contacts, and on every developer clip
with legs in agreement with a reference labelling written here (different code: velocity and
height thresholds on the original, the same hysteresis done run by run)."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes as kp
from keyposes.contacts import clip_contacts, contact_events, detect_contacts, find_holds, foot_legs, runs

from builders import ANKLE_UP, FLOOR
from builders import PLANTED_NAMES as NAMES
from builders import planted_skeleton as _skeleton
from builders import planted_walk as synthetic_walk


def test_synthetic_contacts_are_exact():
    P, truth, apex, hold = synthetic_walk()
    c = detect_contacts(P, NAMES, _skeleton(), 60.0)
    assert c.names == ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase")
    assert c.legs == ((0, 1), (2, 3))
    assert c.floor_cm == pytest.approx(FLOOR)
    np.testing.assert_allclose(c.clearance_cm, [ANKLE_UP, 0, ANKLE_UP, 0], atol=1e-9)
    np.testing.assert_array_equal(c.in_contact, truth)
    assert c.apexes.tolist() == [apex]
    assert hold in c.holds
    # the events are the first and last frame of every span
    expect = sorted({x for k in range(4) for span in runs(truth[:, k]) for x in span})
    assert c.events().tolist() == expect == contact_events(truth).tolist()


def test_thresholds_mean_the_same_at_any_frame_rate():
    """The same motion sampled at 120 fps and at 60 fps (every other frame): the contacts of
    the frames both have agree (thresholds in cm and m/s, speeds times the frame rate)."""
    P, truth, _, _ = synthetic_walk(step_frames=60)
    fast = detect_contacts(P, NAMES, _skeleton(), 120.0)
    slow = detect_contacts(P[::2], NAMES, _skeleton(), 60.0)
    np.testing.assert_array_equal(fast.in_contact, truth)
    assert (fast.in_contact[::2] == slow.in_contact).mean() > 0.97
    # a foot sliding 0.25 cm per frame on the floor: 0.3 m/s at 120 fps (in contact),
    # 1.2 m/s when the same frames are played at 480 fps (not)
    slide = P.copy()
    slide[:, [2, 3], 0] = 0.25 * np.arange(len(P))[:, None]
    slide[:, [2, 3], 1] = [FLOOR + ANKLE_UP, FLOOR]
    assert detect_contacts(slide, NAMES, _skeleton(), 120.0).in_contact[:, :2].all()
    assert not detect_contacts(slide, NAMES, _skeleton(), 480.0).in_contact[:, :2].any()


def test_floor_override_moves_every_height():
    P, _, _, _ = synthetic_walk()
    c = detect_contacts(P, NAMES, _skeleton(), 60.0, floor_cm=FLOOR - 10.0)  # floor 10 cm lower
    assert c.floor_cm == FLOOR - 10.0
    assert not c.in_contact.any()  # every planted foot is now 10 cm above the floor


def test_minimum_span_drops_short_contacts():
    P, truth, _, _ = synthetic_walk()
    c = detect_contacts(P, NAMES, _skeleton(), 60.0, min_span=7)
    # the double supports last 6 frames for the swinging foot's side: dropped where the
    # foot's run is only those 6 frames
    lengths = [b - a + 1 for k in range(4) for a, b in runs(c.in_contact[:, k])]
    assert min(lengths) >= 7
    assert c.in_contact.sum() < truth.sum()


def test_no_feet_says_so():
    P = np.random.default_rng(0).normal(size=(20, 3, 3))
    names = ("Hips", "Spine", "Head")
    c = detect_contacts(P, names, _skeleton(names, (-1, 0, 1)), 30.0)
    assert not c.has_feet and "no foot joint" in c.note
    assert c.to_json("x.bvh")["contacts"] == {}
    m = detect_contacts(P, ("M1", "M2", "M3"), None, 30.0)
    assert not m.has_feet and "no marker labelled" in m.note


def test_foot_legs_across_skeleton_conventions():
    daz = ("hip", "lThigh", "lShin", "lFoot", "lToe", "rThigh", "rShin", "rFoot", "rToe")
    parents = (-1, 0, 1, 2, 3, 0, 5, 6, 7)
    assert foot_legs(daz, _skeleton(daz, parents)) == ((3, 4), (7, 8))
    bandai = ("Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L")
    assert foot_legs(bandai, _skeleton(bandai, (-1, 0, 1, 2, 3))) == ((3, 4),)
    asf = ("root", "lfemur", "ltibia", "lfoot", "ltoes")
    assert foot_legs(asf, _skeleton(asf, (-1, 0, 1, 2, 3))) == ((3, 4),)
    markers = ("LASI", "LHEE", "LTOE", "RANK", "Head", "Foot_Marker1")
    assert foot_legs(markers, None) == ((1,), (2,), (3,), (5,))


def test_holds():
    P = np.zeros((40, 2, 3))
    P[:, 0, 0] = np.arange(40.0)
    P[10:25, 0, 0] = 10.0  # still from frame 10 to 24
    P[30:, :, :] = 5.0  # still from 30 to the end
    assert find_holds(P, hold_frames=5) == ((10, 24), (30, 39))
    assert find_holds(P, hold_frames=12) == ((10, 24),)


def reference_labels(P, fps, *, height=5.0, speed=0.5, min_span=3, up=1):
    """An independent labelling: height over the joint's own 5th-percentile height under
    ``height`` cm; horizontal speed (central differences) under ``speed`` m/s to lock, at most
    twice it to stay; each run of "low and not fast" frames in contact from its first slow
    frame to its end, when that lasts ``min_span`` frames. No drift release."""
    y = P[..., up]
    n = len(y)
    rest = np.sort(y, axis=0)[int(round(0.05 * (n - 1)))]
    low = (y - rest) < height
    flat = P[..., [a for a in range(3) if a != up]]
    d = np.empty_like(flat)
    d[1:-1] = (flat[2:] - flat[:-2]) / 2
    d[0], d[-1] = flat[1] - flat[0], flat[-1] - flat[-2]
    v = np.sqrt((d**2).sum(-1)) * fps / 100
    strong, weak = low & (v < speed), low & (v <= 2 * speed)
    out = np.zeros_like(weak)
    for k in range(weak.shape[1]):
        w = weak[:, k].astype(int)
        run_id = np.cumsum(np.diff(np.concatenate([[0], w])) == 1) * w
        for r in np.unique(run_id[run_id > 0]):
            idx = np.flatnonzero(run_id == r)
            s = idx[strong[idx, k]]
            if len(s) and idx[-1] - s[0] + 1 >= min_span:
                out[s[0] : idx[-1] + 1, k] = True
    return out, (low & (v < speed))


def test_developer_clips_agree_with_the_reference(shared_data):
    seen = 0
    clips = sorted(shared_data.rglob("*.bvh")) + [shared_data / "asfamc" / "01_01.amc"]
    clips += sorted(shared_data.rglob("*.c3d"))  # markers labelled like a foot, z up
    for path in clips:
        clip = kp.make_clip(kp.read(path))
        c = clip_contacts(clip)
        if not c.has_feet:
            continue
        seen += 1
        ref, plain = reference_labels(clip.positions[:, list(c.joints)], clip.fps, up=c.up)
        agree = (ref == c.in_contact).mean()
        assert agree >= 0.95, f"{path.name}: contacts agree with the reference on {agree:.3f} of frames"
        # the thresholds alone, without hysteresis or minimum span, still agree on most frames
        assert (plain == c.in_contact).mean() >= 0.9, path.name
        assert 0.05 < c.in_contact.mean() < 0.99, path.name  # found some contact, not everything
    assert seen >= 10


def test_thresholds_mean_the_same_in_any_length_unit(sample_motion):
    """The same take in a unit ten times smaller (offsets and position channels x 10, ten times
    fewer cm per unit) has the same contacts: every threshold is in cm of world positions."""
    import dataclasses

    m = sample_motion
    sk = m.skeleton
    scaled = dataclasses.replace(sk, offsets=np.asarray(sk.offsets) * 10.0)
    values = np.array(m.values, dtype=float)
    pos = np.zeros(values.shape[1], dtype=bool)
    col = 0
    for chans in sk.channels:
        for c in chans:
            pos[col] = c.endswith("position")
            col += 1
    values[:, pos] *= 10.0
    small = m.replace(skeleton=scaled, values=values, cm_per_unit=m.cm_per_unit / 10.0)
    a = clip_contacts(kp.make_clip(m))
    b = clip_contacts(kp.make_clip(small))
    np.testing.assert_array_equal(a.in_contact, b.in_contact)
    assert a.floor_cm == pytest.approx(b.floor_cm)


def test_a_z_up_clip_is_read_along_its_own_up_axis(sample_motion):
    """A skeletal clip recorded Z up (AMASS keeps its axes, ``Clip.up_axis == "z"``): the same
    take turned a quarter turn, y up made z up, has the same contacts, apexes and floor."""
    import dataclasses

    clip = kp.make_clip(sample_motion)
    P = clip.positions
    turned = dataclasses.replace(clip, positions=np.stack([P[..., 0], -P[..., 2], P[..., 1]], axis=-1), up_axis="z")
    a, b = clip_contacts(clip), clip_contacts(turned)
    assert a.has_feet and a.in_contact.any()
    assert a.up == 1 and b.up == 2
    np.testing.assert_array_equal(a.in_contact, b.in_contact)
    np.testing.assert_array_equal(a.apexes, b.apexes)
    assert a.floor_cm == pytest.approx(b.floor_cm)
    # read along y instead, the turned clip's contacts are not the take's
    wrong = detect_contacts(turned.positions, turned.joint_names, turned.skeleton, turned.fps)
    assert not np.array_equal(wrong.in_contact, a.in_contact)
