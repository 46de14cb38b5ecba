"""The AMASS reader and the body model, on synthetic files with the official layouts (keyposes
ships no SMPL- or AMASS-derived data): joint positions against an independent SMPL forward
kinematics, rotations against the file's, and every malformed file a one-line FormatError."""

from __future__ import annotations

import io
import pickle
import zipfile

import numpy as np
import pytest
import scipy.sparse
from scipy.spatial.transform import Rotation

import keyposes as kp
from keyposes.errors import FormatError
from keyposes.io.amass import read_amass
from keyposes.io.smpl import LAYOUTS, load_body_model
from keyposes.kinematics import joint_positions, local_quaternions

from builders import amass_arrays, body_model_arrays, smpl_positions, write_amass, write_body_model

LAYOUT_NAMES = ("SMPL+H", "SMPL-X", "SMPL")


@pytest.fixture
def files(tmp_path):
    def make(layout="SMPL+H", **kw):
        motion, model = tmp_path / f"{layout}.npz", tmp_path / f"{layout}_model.npz"
        arrays = write_amass(motion, layout, **kw)
        write_body_model(model, layout)
        return motion, model, arrays

    return make


@pytest.mark.parametrize("layout", LAYOUT_NAMES)
def test_joint_positions_are_the_body_models_in_cm(files, layout):
    path, model, arrays = files(layout)
    motion = kp.read(path, body_model=model)
    lay = LAYOUTS[layout]
    assert motion.format == "amass" and motion.up_axis == "z" and motion.positions_known
    assert motion.skeleton.n_joints == lay.n_joints and motion.n_frames == arrays["poses"].shape[0]
    assert motion.n_channels == 3 + 3 * lay.n_joints
    assert motion.fps == pytest.approx(60.0) and motion.cm_per_unit == 100.0 and motion.length_unit == "m"
    assert motion.meta["layout"] == layout and motion.meta["gender"] == "female" and motion.meta["n_betas"] == 16
    # the rest joints: the regressor on the shaped template, computed here from the arrays
    m = body_model_arrays(layout)
    shaped = m["v_template"] + m["shapedirs"] @ arrays["betas"][: m["shapedirs"].shape[2]]
    rest = m["J_regressor"] @ shaped
    expected_cm = smpl_positions(arrays, rest, layout) * 100.0
    np.testing.assert_allclose(joint_positions(motion) * motion.cm_per_unit, expected_cm, atol=1e-9)


@pytest.mark.parametrize("layout", LAYOUT_NAMES)
def test_rotations_are_the_files(files, layout):
    path, _, arrays = files(layout)
    motion = read_amass(path)
    n = motion.n_frames
    q = local_quaternions(motion)
    want = Rotation.from_rotvec(arrays["poses"].reshape(-1, 3)).as_quat()[:, [3, 0, 1, 2]].reshape(q.shape)
    dot = np.abs(np.sum(q * want, axis=-1))  # q and -q are one rotation
    assert dot.min() > 1 - 1e-12
    # Euler channels continuous over time: no frame-to-frame step near a full turn
    rot = motion.skeleton.rotation_columns()
    assert np.abs(np.diff(motion.values[:, rot], axis=0)).max() < 90.0
    np.testing.assert_allclose(motion.values[:, :3], arrays["trans"], atol=0)  # no model: root path = trans
    assert n == arrays["trans"].shape[0]


def test_without_a_body_model_bones_have_no_length(files):
    path, _, _ = files()
    motion = kp.read(path)
    assert not motion.positions_known and not np.any(motion.skeleton.offsets)
    assert "unavailable" in motion.meta["positions"] and motion.meta["body_model"] is None


def test_smplx_parts_alone_read_as_poses_and_must_agree_with_it(files, tmp_path):
    path, model, arrays = files("SMPL-X")
    with_poses = read_amass(path, body_model=model)
    parts_only = tmp_path / "parts.npz"
    write_amass(parts_only, "SMPL-X", drop=("poses",))
    np.testing.assert_array_equal(read_amass(parts_only, body_model=model).values, with_poses.values)
    body = arrays["pose_body"].copy()
    body[3, 5] += 0.1
    bad = tmp_path / "disagree.npz"
    write_amass(bad, "SMPL-X", pose_body=body)
    with pytest.raises(FormatError, match=r"disagree.npz: array 'poses': differs from its SMPL-X parts .* 0\.1 rad"):
        read_amass(bad)


def test_body_model_of_another_layout_is_named(files, tmp_path):
    path, _, _ = files("SMPL+H")
    other = tmp_path / "x.npz"
    write_body_model(other, "SMPL-X")
    with pytest.raises(FormatError, match=r"SMPL\+H \(52 joints\) and the body model .*x.npz is SMPL-X \(55 joints\)"):
        read_amass(path, body_model=other)


def test_betas_beyond_the_models_shape_directions_are_dropped(files, tmp_path):
    path, _, arrays = files()
    small = tmp_path / "ten.npz"
    write_body_model(small, n_shape=10)
    m = load_body_model(small)
    assert m.n_shape == 10
    a = body_model_arrays(n_shape=10)
    want = a["J_regressor"] @ (a["v_template"] + a["shapedirs"] @ arrays["betas"][:10])
    np.testing.assert_allclose(m.rest_joints(arrays["betas"]), want, atol=1e-12)
    read_amass(path, body_model=small)  # 16 betas, 10 directions: reads


def test_cleaned_pickle_model_reads_as_the_npz(files, tmp_path):
    path, model, _ = files()
    arrays = body_model_arrays()
    arrays["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])  # as the SMPL pickles store it
    pkl = tmp_path / "model.pkl"
    pkl.write_bytes(pickle.dumps(arrays, protocol=2))
    np.testing.assert_allclose(
        read_amass(path, body_model=pkl).values, read_amass(path, body_model=model).values, atol=1e-12
    )


class _Ch:  # stands for chumpy's Ch: pickled under chumpy's module name below
    def __init__(self, x):
        self.x = x


_Ch.__module__, _Ch.__qualname__ = "chumpy.ch", "Ch"


class _Evil:
    def __reduce__(self):
        import os

        return (os.system, ("touch pwned",))


def test_pickles_with_anything_but_arrays_are_refused_without_running_them(tmp_path, monkeypatch):
    import sys
    import types

    monkeypatch.chdir(tmp_path)
    fake = types.ModuleType("chumpy.ch")
    fake.Ch = _Ch
    monkeypatch.setitem(sys.modules, "chumpy", types.ModuleType("chumpy"))
    monkeypatch.setitem(sys.modules, "chumpy.ch", fake)
    arrays = body_model_arrays()
    arrays["shapedirs"] = _Ch(arrays["shapedirs"])
    (tmp_path / "chumpy.pkl").write_bytes(pickle.dumps(arrays, protocol=2))
    with pytest.raises(FormatError, match=r"chumpy.pkl: holds chumpy objects \(chumpy.ch.Ch\).*convert the model"):
        load_body_model(tmp_path / "chumpy.pkl")
    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"v_template": _Evil()}))
    with pytest.raises(FormatError, match=r"evil.pkl: holds a (posix|nt|os)\.system object"):
        load_body_model(tmp_path / "evil.pkl")
    assert not (tmp_path / "pwned").exists()


# ------------------------------------------------------------------ malformed files


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _case(tmp_path, name, **changes):
    drop = tuple(k for k, v in changes.items() if v is None)
    arrays = {k: v for k, v in {**amass_arrays(), **changes}.items() if k not in drop}
    p = tmp_path / name
    p.write_bytes(_npz_bytes(**arrays))
    return p


N = amass_arrays()["poses"].shape[0]
nan_poses = amass_arrays()["poses"].copy()
nan_poses[7, 4] = np.nan


@pytest.mark.parametrize(
    "name, changes, match",
    [
        ("no_trans", {"trans": None}, r"array 'trans': missing"),
        ("no_poses", {"poses": None}, r"array 'poses': missing: an AMASS motion has 'poses'"),
        ("no_rate", {"mocap_framerate": None}, r"array 'mocap_framerate': missing: the frame rate is"),
        ("wide", {"poses": np.zeros((N, 150))}, r"array 'poses': has shape \(90, 150\), expected \(n_frames, 156\)"),
        ("short_trans", {"trans": np.zeros((N - 1, 3))}, r"array 'trans': has shape \(89, 3\), expected \(90, 3\)"),
        ("nan", {"poses": nan_poses}, r"array 'poses': holds a value that is not finite \(nan\) at frame 7"),
        ("zero_rate", {"mocap_framerate": np.array(0.0)}, r"array 'mocap_framerate': is 0.0, expected a positive"),
        ("fast", {"mocap_framerate": np.array(1e9)}, r"array 'mocap_framerate': is 1e\+09 frames per second, outside"),
        ("text_poses", {"poses": np.array(["a"] * 156 * N).reshape(N, 156)}, r"array 'poses': has dtype <U1"),
        ("no_frames", {"poses": np.zeros((0, 156)), "trans": np.zeros((0, 3))}, r"array 'poses': holds no frames"),
    ],
)
def test_malformed_arrays_give_one_line_naming_the_file_and_array(tmp_path, name, changes, match):
    p = _case(tmp_path, f"{name}.npz", **changes)
    with pytest.raises(FormatError, match=match) as info:
        kp.read(p)
    assert str(info.value).startswith(str(p)) and "\n" not in str(info.value)


def test_object_arrays_are_never_unpickled(tmp_path):
    p = tmp_path / "objects.npz"
    arrays = amass_arrays()
    arrays["poses"] = np.array([_Evil()], dtype=object)
    np.savez(p, **arrays)
    with pytest.raises(FormatError, match=r"objects.npz: array 'poses': holds Python objects \(a pickle\)"):
        kp.read(p)


def test_an_unreadable_gender_does_not_stop_the_clip(tmp_path):
    p = tmp_path / "gender.npz"
    arrays = amass_arrays()
    arrays["gender"] = np.array([_Evil()], dtype=object)
    np.savez(p, **arrays)
    assert kp.read(p).meta["gender"] is None


@pytest.mark.parametrize(
    "data, match",
    [
        (pickle.dumps({"poses": [1, 2]}), r"looks like a Python pickle"),
        (b"\x93NUMPY\x01\x00" + b"x" * 40, r"is a single .npy array"),
        (b"hello, not a zip", r"is not an .npz \(zip\) archive"),
        (b"", r"is not an .npz \(zip\) archive"),
    ],
)
def test_not_an_npz(tmp_path, data, match):
    p = tmp_path / "clip.npz"
    p.write_bytes(data)
    with pytest.raises(FormatError, match=match):
        kp.read(p)


def test_a_header_declaring_more_data_than_the_member_holds_allocates_nothing(tmp_path):
    # a member whose .npy header declares 10**12 frames: refused from the header, before any allocation
    header = np.lib.format.header_data_from_array_1_0(np.zeros((2, 156)))
    header["shape"] = (10**12, 156)
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    buf.write(b"\0" * 64)
    p = tmp_path / "liar.npz"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("poses.npy", buf.getvalue())
        for k, v in amass_arrays().items():
            if k != "poses":
                b = io.BytesIO()
                np.save(b, v)
                zf.writestr(f"{k}.npy", b.getvalue())
    with pytest.raises(FormatError, match=r"array 'poses': declares shape \(1000000000000, 156\)"):
        kp.read(p)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"J_regressor": None}, r"array 'J_regressor': missing"),
        ({"J_regressor": np.zeros((30, 208))}, r"regresses 30 joints; SMPL has 24, SMPL\+H 52, SMPL-X 55"),
        (
            {"shapedirs": np.zeros((10, 3, 4))},
            r"array 'shapedirs': has shape \(10, 3, 4\), expected \(208, 3, n_shape\)",
        ),
        ({"kintree_table": np.zeros((2, 52), dtype=np.int64)}, r"array 'kintree_table': is not the SMPL\+H joint tree"),
        ({"v_template": np.full((208, 3), np.inf)}, r"array 'v_template': holds values that are not finite"),
        ({"v_template": np.full((208, 3), 1e307)}, r"array 'v_template': gives joints past 1e\+10 cm"),
    ],
)
def test_malformed_body_models(files, tmp_path, change, match):
    path, _, _ = files()
    arrays = {k: v for k, v in {**body_model_arrays(), **change}.items() if v is not None}
    model = tmp_path / "bad_model.npz"
    np.savez(model, **arrays)
    with pytest.raises(FormatError, match=match) as info:
        kp.read(path, body_model=model)
    assert str(info.value).startswith(str(model))


def test_fuzz_cases_that_once_escaped_are_format_errors(files, tmp_path):
    path, model, arrays = files()
    # a .npy header that is not a Python literal (numpy's tokenizer raised TokenError)
    raw = io.BytesIO()
    np.save(raw, arrays["trans"])
    data = bytearray(raw.getvalue())
    data[data.index(b"(")] = ord("[")
    p = tmp_path / "header.npz"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("trans.npy", bytes(data))
        for k, v in arrays.items():
            if k != "trans":
                b = io.BytesIO()
                np.save(b, v)
                zf.writestr(f"{k}.npy", b.getvalue())
    with pytest.raises(FormatError, match=r"array 'trans': is not a valid .npy array"):
        kp.read(p)
    # a kintree_table saved as floats reads (its root entry was written into a read-only buffer)
    m = body_model_arrays()
    m["kintree_table"] = m["kintree_table"].astype(np.float64)
    floats = tmp_path / "float_kintree.npz"
    np.savez(floats, **m)
    assert kp.read(path, body_model=floats).positions_known
    # rotation vectors and translations near the float limit
    poses = arrays["poses"].copy()
    poses[3, 6:9] = 1e308  # joint 2, right_hip
    huge = tmp_path / "huge.npz"
    write_amass(huge, poses=poses)
    with pytest.raises(FormatError, match=r"array 'poses': the rotation of joint right_hip at frame 3 is too large"):
        kp.read(huge)
    trans = arrays["trans"].copy()
    trans[5] = 1.7e308
    far = tmp_path / "far.npz"
    write_amass(far, trans=trans)
    with pytest.raises(FormatError, match=r"array 'trans': at frame 5 the pelvis is 1.7e\+308 m away, past 1e\+10 cm"):
        kp.read(far, body_model=model)


def test_fuzz_short_run_finds_only_clean_reads_and_format_errors_in_amass_files():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
    import fuzz_readers

    s = fuzz_readers.run(["amass"], cases=300, seed=11, jobs=2, timeout=30, memory_mb=2048)["amass"]
    assert s["cases"] == 300 and s["clean"] + s["format_error"] == 300, s
    assert s["clean"] > 0 and s["format_error"] > 0
