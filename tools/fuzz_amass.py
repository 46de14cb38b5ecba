"""The AMASS part of the reader fuzzer (``tools/fuzz_readers.py --formats amass``).

Seeds are synthetic (keyposes ships no AMASS or SMPL data): short motions in the SMPL+H,
SMPL-X (named parts and ``poses``) and SMPL layouts, and one SMPL+H motion read with a
synthetic body model of the official layout, so the model reader is fuzzed too.

An ``.npz`` is a zip of ``.npy`` members with CRC-32 checksums, so flipped bytes mostly end
at the zip layer. Most mutations therefore work on the members and write a valid zip again:
a member dropped, renamed or duplicated; an array replaced by one of another shape or dtype,
with NaN, infinities, huge or empty values, a 0-d or a pickled object array; bytes of a
member's ``.npy`` header or data changed. The rest mutate the archive's bytes.
"""

from __future__ import annotations

import io
import random
import warnings
import zipfile

import numpy as np

__all__ = ["SUFFIXES", "mutate", "seeds"]

#: Case file suffixes: the motion, and the body model when the case has one.
SUFFIXES = (".npz", ".model.npz")
N_FRAMES = 12
# the SMPL tree's parents (22 body joints), and the finger chains of SMPL+H / SMPL-X
_BODY = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]


def _hand(wrist, first):
    return [wrist if k == 0 else first + 3 * f + k - 1 for f in range(5) for k in range(3)]


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _motion(n_joints: int, rng: np.random.Generator, smplx: bool) -> dict:
    poses = 0.4 * np.sin(np.linspace(0, 3, N_FRAMES)[:, None] + rng.uniform(0, 6, size=3 * n_joints))
    arrays = {
        "poses": poses,
        "trans": rng.normal(size=(N_FRAMES, 3)),
        "betas": rng.normal(size=16),
        "gender": np.array("male"),
    }
    if smplx:
        arrays.update(
            root_orient=poses[:, :3],
            pose_body=poses[:, 3:66],
            pose_jaw=poses[:, 66:69],
            pose_eye=poses[:, 69:75],
            pose_hand=poses[:, 75:],
            mocap_frame_rate=np.array(30.0),
        )
    else:
        arrays["mocap_framerate"] = np.array(120.0)
    return arrays


def seeds() -> list[dict[str, bytes]]:
    """The seed cases: dicts of suffix -> bytes."""
    rng = np.random.default_rng(2026)
    out = [
        {".npz": _npz(_motion(52, rng, False))},
        {".npz": _npz(_motion(55, rng, True))},
        {".npz": _npz(_motion(24, rng, False))},
    ]
    parents = _BODY + _hand(20, 22) + _hand(21, 37)
    n = len(parents)
    model = {
        "v_template": rng.normal(size=(2 * n, 3)),
        "shapedirs": rng.normal(scale=0.01, size=(2 * n, 3, 10)),
        "J_regressor": np.kron(np.eye(n), [[0.5, 0.5]]),
        "kintree_table": np.array([[2**32 - 1, *parents[1:]], list(range(n))], dtype=np.int64),
    }
    out.append({".npz": _npz(_motion(52, rng, False)), ".model.npz": _npz(model)})
    return out


def _hostile_array(a: np.ndarray, rng: random.Random) -> np.ndarray | bytes:
    """A replacement for array ``a`` (or raw ``.npy`` bytes for a pickled object array)."""
    choice = rng.randrange(12)
    if choice == 0:  # one more or one fewer column / frame
        axis = rng.randrange(max(a.ndim, 1)) if a.ndim else 0
        shape = list(a.shape) or [1]
        shape[axis] = max(0, shape[axis] + rng.choice([-1, 1, 7]))
        return np.resize(a, shape)
    if choice == 1 and a.size:  # a non-finite or extreme value somewhere
        b = np.array(a, dtype=np.float64).reshape(-1)
        b[rng.randrange(b.size)] = rng.choice([np.nan, np.inf, -np.inf, 1e308, -1e308, 1e-320])
        return b.reshape(a.shape)
    if choice == 2:
        return np.zeros((0,) + a.shape[1:])
    if choice == 3:
        return np.array(rng.choice([0.0, -1.0, 1e308, np.nan]))
    if choice == 4:  # another dtype
        dtype = rng.choice([np.float32, np.float16, np.int8, np.uint64, np.bool_, np.complex128, "S3", "U2"])
        try:
            return np.asarray(a).astype(dtype)
        except (ValueError, TypeError, OverflowError):
            return np.zeros(a.shape, dtype=dtype)
    if choice == 5:  # a pickled object array (never unpickled by keyposes)
        buf = io.BytesIO()
        np.save(buf, np.array([None, "x"], dtype=object), allow_pickle=True)
        return buf.getvalue()
    if choice == 6:
        return a.reshape(-1)
    if choice == 7:
        return np.asfortranarray(np.array(a, ndmin=2)).T if a.ndim else a
    if choice == 8:
        return np.ones(a.shape + (2,)) if a.ndim < 3 else a[..., 0]
    if choice == 9:  # a long clip, to reach the loops over frames
        return np.repeat(a, rng.choice([50, 500]), axis=0) if a.ndim >= 1 and a.shape[0] > 1 else a
    if choice == 10:
        return np.array("female" * rng.randint(1, 100))
    return np.full(a.shape, rng.choice([0.0, 1e5, -3.14159, 2 * np.pi]))


def _members(data: bytes) -> dict[str, bytes] | None:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            return {i.filename: zf.read(i) for i in zf.infolist()}
    except Exception:  # noqa: BLE001 (a previous mutation broke the archive: mutate its bytes instead)
        return None


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    return buf.getvalue()


def mutate(data: bytes, rng: random.Random, mutate_bytes) -> bytes:
    """One mutation of an ``.npz`` case file; ``mutate_bytes`` mutates raw bytes."""
    members = _members(data)
    if members is None or not members or rng.random() < 0.12:
        return mutate_bytes(data, rng)
    names = sorted(members)
    name = rng.choice(names)
    choice = rng.randrange(6)
    if choice == 0:  # drop a member
        del members[name]
    elif choice == 1:  # rename one (to another array's name, or a near miss)
        target = rng.choice(names + ["poses.npy", "mocap_frame_rate.npy", "pose_hand.npy", "x.npy", "poses"])
        members[target] = members.pop(name)
    elif choice in (2, 3):  # replace an array
        try:
            a = np.load(io.BytesIO(members[name]), allow_pickle=False)
        except Exception:  # noqa: BLE001 (already damaged: replace it with zeros)
            a = np.zeros(3)
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                new = _hostile_array(np.asarray(a), rng)
        except (ValueError, TypeError, OverflowError):  # e.g. text to float: zeros of its shape instead
            new = np.zeros(np.shape(a))
        if isinstance(new, bytes):
            members[name] = new
        else:
            buf = io.BytesIO()
            np.save(buf, new, allow_pickle=False)
            members[name] = buf.getvalue()
    elif choice == 4:  # the .npy bytes themselves, mostly the header (its first 128 bytes)
        raw = bytearray(members[name])
        if raw:
            at = rng.randrange(min(len(raw), 128)) if rng.random() < 0.7 else rng.randrange(len(raw))
            raw[at] = rng.randrange(256) if rng.random() < 0.5 else ord(rng.choice("0123456789(),' <>fi"))
        members[name] = bytes(raw)
    else:  # an extra member: another array's bytes under a new name, or not an array at all
        extra = rng.choice(["extra.npy", "notes.txt", "dir/poses.npy", "poses.npy.npy"])
        members[extra] = members[name] if rng.random() < 0.5 else bytes(rng.randrange(256) for _ in range(40))
    return _zip(members)
