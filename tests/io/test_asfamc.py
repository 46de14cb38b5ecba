"""ASF/AMC reading: a hand-worked skeleton, bad input, and FK equal to CMU's own BVH of the take."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.errors import FormatError
from keyposes.io.asfamc import read_asfamc
from keyposes.kinematics import end_site_positions, joint_positions, local_quaternions
from keyposes.motion import Skeleton
from keyposes.rotations import quat_angle

ASF = """# a comment line
:version 1.10
:name TEST
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
   free text: ignored
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx
    limits (-180 180)
  end
  begin
     id 2
     name b
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
  end
  begin
     id 3
     name c
     direction 0 0 1
     length 3
     axis 0 0 0 XYZ
    dof rx ry rz
    limits (-180 180)
           (-180 180)
           (-180 180)
  end
:hierarchy
  begin
    root a c
    a b
  end
"""

AMC = """#!OML:ASF test.asf
# another comment
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
a 90
c 0 0 0
2
root 1 2 3 0 0 90
a 0
c 10 20 30
"""


def write(tmp_path, asf=ASF, amc=AMC, crlf=True):
    nl = "\r\n" if crlf else "\n"
    pa, pm = tmp_path / "t.asf", tmp_path / "t.amc"
    pa.write_bytes(asf.replace("\n", nl).encode())
    pm.write_bytes(amc.replace("\n", nl).encode())
    return pa, pm


def test_hand_worked_skeleton(tmp_path):
    m = read_asfamc(*write(tmp_path))
    sk = m.skeleton
    assert sk.names == ("root", "a", "b", "c")
    assert m.format == "asfamc" and m.length_unit == "cmu"
    assert m.cm_per_unit == pytest.approx(2.54 / 0.45)
    assert m.frame_time == pytest.approx(1 / 120)
    assert m.values.shape == (2, 6 + 3 * 3)
    assert m.meta["amc_first_frame"] == 1
    # joints sit at bone starts: b at the end of a, c at the root
    np.testing.assert_allclose(sk.offsets, [[0, 0, 0], [0, 0, 0], [2, 0, 0], [0, 0, 0]])
    p = joint_positions(m)
    e = end_site_positions(m)  # ends of b and c, in skeleton order of the end sites
    # frame 1: a's axis is Rz(90), so its rx = 90 turns about C x = world y: (2,0,0) -> (0,0,-2)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 2, 3], [1, 2, 1], [1, 2, 3]], atol=1e-12)
    # b has no dof and an identity axis: it carries on along y, unrotated by a's turn about y
    np.testing.assert_allclose(e[0], [[1, 3, 1], [1, 2, 6]], atol=1e-12)
    # frame 2: the root turned 90 about z takes a's x direction to y
    np.testing.assert_allclose(p[1, 2], [1, 4, 3], atol=1e-12)
    # c: rx ry rz on an identity axis is Rz Ry Rx, written as ZYX channels unchanged
    np.testing.assert_allclose(m.values[1, 12:15], [30, 20, 10], atol=1e-9)


def test_lf_endings_and_options(tmp_path):
    m = read_asfamc(*write(tmp_path, crlf=False), length_unit="cm", frame_time=1 / 60)
    assert m.cm_per_unit == 1.0 and m.length_unit == "cm"
    assert m.fps == pytest.approx(60)


@pytest.mark.parametrize(
    "which, old, new, line, words",
    [
        ("amc", "c 10 20 30", "c 10 20", 12, "expected 3"),
        ("amc", "c 10 20 30", "c 10 x 30", 12, "numbers"),
        ("amc", "a 0\n", "a 0\nzz 1\n", 12, "'zz' is not in the skeleton"),
        ("amc", "a 90\n", "", 5, "no values for 'a'"),
        ("amc", "2\n", "3\n", 9, "expected frame 2"),
        ("asf", "length 2\n", "length two\n", 20, "numbers"),
        ("asf", "  begin\n    root a c", "  begin\n    root a c zz", 45, "unknown bone 'zz'"),
        ("asf", "    dof rx\n", "    dof rx l\n", 22, "unsupported"),
        ("asf", "     direction 0 1 0\n", "", 25, "needs a direction"),  # the bone's begin
    ],
)
def test_bad_input_names_file_and_line(tmp_path, which, old, new, line, words):
    asf, amc = ASF, AMC
    if which == "amc":
        assert old in amc
        amc = amc.replace(old, new, 1)
    else:
        assert old in asf
        asf = asf.replace(old, new, 1)
    pa, pm = write(tmp_path, asf, amc)
    with pytest.raises(FormatError) as info:
        read_asfamc(pa, pm)
    err = info.value
    assert err.path == str(pm if which == "amc" else pa)
    assert err.line == line
    assert words in err.message


@pytest.mark.parametrize("section", [":bonedata", ":hierarchy", ":root"])
def test_missing_section(tmp_path, section):
    asf = ASF.replace(section, ":" + section[1:] + "_gone")
    pa, pm = write(tmp_path, asf, AMC)
    with pytest.raises(FormatError, match=f"missing {section}"):
        read_asfamc(pa, pm)


def test_missing_file_is_a_format_error(tmp_path):
    pa, _ = write(tmp_path)
    with pytest.raises(FormatError, match="cannot read"):
        read_asfamc(pa, tmp_path / "nope.amc")


# ASF bone -> the CMU BVH joint at the same place (a BVH joint sits where the ASF bone starts)
CMU_NAMES = dict(
    root="Hips",
    lhipjoint="LHipJoint",
    lfemur="LeftUpLeg",
    ltibia="LeftLeg",
    lfoot="LeftFoot",
    ltoes="LeftToeBase",
    rhipjoint="RHipJoint",
    rfemur="RightUpLeg",
    rtibia="RightLeg",
    rfoot="RightFoot",
    rtoes="RightToeBase",
    lowerback="LowerBack",
    upperback="Spine",
    thorax="Spine1",
    lowerneck="Neck",
    upperneck="Neck1",
    head="Head",
    lclavicle="LeftShoulder",
    lhumerus="LeftArm",
    lradius="LeftForeArm",
    lwrist="LeftHand",
    lhand="LeftFingerBase",
    lfingers="LeftHandIndex1",
    lthumb="LThumb",
    rclavicle="RightShoulder",
    rhumerus="RightArm",
    rradius="RightForeArm",
    rwrist="RightHand",
    rhand="RightFingerBase",
    rfingers="RightHandIndex1",
    rthumb="RThumb",
)
# The BVH converter puts every child of a branching bone at that bone's start: it drops the
# lengths of thorax (neck and both clavicles hang from it) and of the wrists (hand and thumb).
DROPPED = ("thorax", "lwrist", "rwrist")


@pytest.fixture(scope="module")
def cmu_pair(shared_data):
    from keyposes.io import read

    asf = read(shared_data / "asfamc/01_01.amc")  # finds 01.asf beside it
    bvh = read(shared_data / "cmu/01_01.bvh")
    ia = [asf.skeleton.names.index(k) for k in CMU_NAMES]
    ib = [bvh.skeleton.names.index(v) for v in CMU_NAMES.values()]
    return asf, bvh, ia, ib


def _converter_skeleton(sk):
    off = sk.offsets.copy()
    for j, p in enumerate(sk.parents):
        if p >= 0 and sk.names[p] in DROPPED:
            off[j] = 0.0
    return Skeleton(sk.names, sk.parents, off, sk.channels, sk.end_sites)


def test_cmu_asfamc_matches_its_bvh(cmu_pair):
    asf, bvh, ia, ib = cmu_pair
    assert asf.n_frames == 2751 and bvh.n_frames == 2752  # the BVH adds a T-pose first
    assert asf.n_channels == bvh.n_channels == 96
    assert asf.length_unit == "cmu"
    pa = joint_positions(asf)[:, ia]
    pb = joint_positions(bvh)[1:, ib]
    d = np.linalg.norm(pa - pb, axis=-1)
    # same units and axes: joints below the dropped segments agree to the BVH's 4 decimals
    below = np.array([not _above(asf.skeleton, j, DROPPED) for j in ia])
    assert below.sum() == 14
    assert d[:, below].max() < 2e-4
    # with the converter's dropped lengths mimicked, all 31 joints agree in every frame
    mimic = asf.replace(skeleton=_converter_skeleton(asf.skeleton))
    d_all = np.linalg.norm(joint_positions(mimic)[:, ia] - pb, axis=-1)
    assert d_all.max() < 2e-4
    # unmimicked, the neck is off by exactly the dropped thorax length (2.06488 units, 11.65 cm)
    neck = list(CMU_NAMES).index("lowerneck")
    np.testing.assert_allclose(d[:, neck], 2.06488, atol=2e-4)
    # the local rotations are the same, joint by joint
    ang = quat_angle(local_quaternions(asf)[:, ia], local_quaternions(bvh)[1:, ib])
    assert np.degrees(ang.max()) < 2e-4


def _above(sk, j, names):
    p = sk.parents[j]
    while p >= 0:
        if sk.names[p] in names:
            return True
        p = sk.parents[p]
    return False


def test_cmu_asfamc_writes_as_bvh(cmu_pair, tmp_path):
    from keyposes.io.bvh import read_bvh, write_bvh

    asf = cmu_pair[0].frames(0, 50)
    out = write_bvh(asf, tmp_path / "01_01_from_amc.bvh")
    back = read_bvh(out)
    assert back.skeleton.names == asf.skeleton.names
    np.testing.assert_allclose(joint_positions(back), joint_positions(asf), atol=1e-9)


@pytest.mark.parametrize("which", ["asf", "amc"])
@pytest.mark.parametrize(
    "content, words",
    [
        (b"#!OML:ASF t.asf\n" + bytes(range(256)) * 8, "NUL byte at byte offset 16: this is a binary file"),
        (b":DEGREES\n1\nroot \x07\x1b\x9c 1 2\n", "control byte 0x07 at byte offset 16: this is a binary file"),
        (
            bytes(range(0x80, 0x100)) * 8,
            "is not UTF-8 text and 100 % of the bytes are not ASCII: this is a binary file",
        ),
    ],
)
def test_binary_files_are_refused_up_front(tmp_path, which, content, words):
    pa, pm = write(tmp_path)
    (pa if which == "asf" else pm).write_bytes(content)
    with pytest.raises(FormatError) as info:
        read_asfamc(pa, pm)
    err = info.value
    assert err.path == str(pa if which == "asf" else pm)
    assert words in err.message
    assert err.message.endswith("ASF skeleton text" if which == "asf" else "AMC motion text")
    assert len(err.message) < 150


def test_random_bytes_as_amc_are_a_short_binary_file_error(tmp_path):
    pa, pm = write(tmp_path)
    pm.write_bytes(np.random.default_rng(0).bytes(2000))
    with pytest.raises(FormatError, match="this is a binary file, expected AMC motion text") as info:
        read_asfamc(pa, pm)
    assert len(info.value.message) < 150


def test_latin1_comment_is_still_read(tmp_path):
    pa, pm = write(tmp_path)
    pa.write_bytes(b"# squelette \xe9tudi\xe9 \xb0\n" + ASF.encode())
    assert read_asfamc(pa, pm).skeleton.names == ("root", "a", "b", "c")


def test_quoted_tokens_are_cut_to_a_printable_excerpt(tmp_path):
    long_line = "zz" + "\u00e9\u200b" * 150  # printable and unprintable, 302 characters
    pa, pm = write(tmp_path, amc=AMC.replace("a 0\n", f"a 0\n{long_line} 1\n", 1))
    with pytest.raises(FormatError) as info:
        read_asfamc(pa, pm)
    msg = info.value.message
    assert msg.startswith("segment 'zz") and "is not in the skeleton" in msg
    assert "(302 characters)" in msg and "\u200b" not in msg and "\\u200b" in msg
    assert len(msg) < 100
    pa, pm = write(tmp_path, amc=":DEGREES\n" + "x" * 300 + "\n")
    with pytest.raises(FormatError, match=r"expected a frame number, found 'x+'\.\.\. \(300 characters\)$"):
        read_asfamc(pa, pm)


def test_line_numbers_follow_lone_carriage_returns(tmp_path):
    pa, pm = write(tmp_path)
    pm.write_bytes(AMC.replace("c 10 20 30", "c 10 20").replace("\n", "\r").encode())
    with pytest.raises(FormatError) as info:
        read_asfamc(pa, pm)
    assert info.value.line == 12
