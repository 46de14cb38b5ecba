"""The SMPL family's kinematic trees, and the rest joints of a body from the user's model file.

keyposes ships no SMPL data (the models' licences forbid redistribution): the joint tree
below is the published structure (names and parents of the SMPL, SMPL+H and SMPL-X joints),
and the bone offsets come from the user's own model file, given as ``--body-model PATH``.
The rest joints of a body of shape ``betas`` are the model's joint regressor applied to its
shaped template, ``J = J_regressor @ (v_template + shapedirs @ betas)``, which is linear in
``betas``; :func:`load_body_model` folds the regressor into the template and the shape
directions once, so each clip costs a (n_joints, 3, n_betas) product.

Model files read (see ``docs/formats.md``):

* ``.npz`` (SMPL+H ``model.npz`` as AMASS distributes it, SMPL-X ``SMPLX_*.npz``, an SMPL
  model saved as ``.npz``): ``v_template`` (V, 3), ``shapedirs`` (V, 3, S), ``J_regressor``
  (J, V) dense, optionally ``kintree_table`` (2, J). Read with the same checks as the
  motion files, never unpickling anything.
* ``.pkl`` without chumpy objects (the "cleaned" SMPL pickles): unpickled by an unpickler that
  builds NumPy arrays and SciPy sparse matrices and nothing else. The original SMPL pickles
  hold chumpy objects; they are refused in one line with how to convert them.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import io
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from keyposes.errors import FormatError
from keyposes.io._npz import open_npz
from keyposes.io._text import read_regular_file

__all__ = ["BODY_JOINTS", "LAYOUTS", "MAX_CM", "BodyModel", "Layout", "layout_of_width", "load_body_model"]

#: Lengths past this many cm cannot be measured (the other readers' limit): metres times 100
#: and sums of offsets stay finite below it.
MAX_CM = 1e10
#: The 22 body joints every SMPL-family model shares, in model order.
BODY_JOINTS = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
)
_BODY_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
_FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # the MANO order, three joints each


def _hand(side: str, wrist: int, first: int) -> tuple[list[str], list[int]]:
    """Names and parents of one hand's 15 joints, the first at index ``first``."""
    names, parents = [], []
    for f, finger in enumerate(_FINGERS):
        for k in range(3):
            names.append(f"{side}_{finger}{k + 1}")
            parents.append(wrist if k == 0 else first + 3 * f + k - 1)
    return names, parents


@dataclass(frozen=True)
class Layout:
    """One member of the family: its joints and the width of a frame of axis-angle poses.

    Attributes
    ----------
    name : str
        ``"SMPL"``, ``"SMPL+H"`` or ``"SMPL-X"``.
    names : tuple of str, length n_joints
    parents : tuple of int, length n_joints
        ``-1`` for the pelvis.
    """

    name: str
    names: tuple[str, ...]
    parents: tuple[int, ...]

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def width(self) -> int:
        """Values per frame of ``poses``: three (an axis-angle vector, radians) per joint."""
        return 3 * self.n_joints


def _layouts() -> dict[str, Layout]:
    body_n, body_p = list(BODY_JOINTS), list(_BODY_PARENTS)
    smpl = Layout("SMPL", (*body_n, "left_hand", "right_hand"), (*body_p, 20, 21))
    ln, lp = _hand("left", 20, 22)
    rn, rp = _hand("right", 21, 37)
    smplh = Layout("SMPL+H", tuple(body_n + ln + rn), tuple(body_p + lp + rp))
    ln, lp = _hand("left", 20, 25)
    rn, rp = _hand("right", 21, 40)
    smplx = Layout(
        "SMPL-X", tuple(body_n + ["jaw", "left_eye", "right_eye"] + ln + rn), tuple(body_p + [15, 15, 15] + lp + rp)
    )
    return {layout.name: layout for layout in (smpl, smplh, smplx)}


#: The layouts by name.
LAYOUTS: dict[str, Layout] = _layouts()


def layout_of_width(width: int) -> Layout | None:
    """The layout whose frame of poses has ``width`` values (72, 156, 165), else ``None``."""
    return next((lay for lay in LAYOUTS.values() if lay.width == width), None)


def layout_of_joints(n_joints: int) -> Layout | None:
    """The layout with ``n_joints`` joints (24, 52, 55), else ``None``."""
    return next((lay for lay in LAYOUTS.values() if lay.n_joints == n_joints), None)


@dataclass(frozen=True, eq=False)
class BodyModel:
    """What keyposes keeps of a model file: the rest joints as a linear function of the shape.

    Attributes
    ----------
    path : str
    layout : Layout
        The member of the family, from the number of joints of the regressor.
    joints_template : ndarray of shape (n_joints, 3)
        ``J_regressor @ v_template``, metres, the model's own axes (y up).
    joint_dirs : ndarray of shape (n_joints, 3, n_shape)
        ``J_regressor @ shapedirs``: metres per unit of each shape coefficient.
    """

    path: str
    layout: Layout
    joints_template: np.ndarray
    joint_dirs: np.ndarray

    @property
    def n_shape(self) -> int:
        return int(self.joint_dirs.shape[2])

    def rest_joints(self, betas) -> np.ndarray:
        """Rest joint positions of the body of shape ``betas``, shape (n_joints, 3), metres.

        Parameters
        ----------
        betas : array_like of shape (n_betas,)
            Shape coefficients; the first ``min(n_betas, n_shape)`` are used (AMASS stores
            16, an SMPL model has 10 directions).
        """
        b = np.asarray(betas, dtype=np.float64).reshape(-1)
        k = min(b.size, self.n_shape)
        with np.errstate(all="ignore"):  # the caller checks the result is finite
            return self.joints_template + self.joint_dirs[:, :, :k] @ b[:k]


def load_body_model(path) -> BodyModel:
    """Read an SMPL, SMPL+H or SMPL-X model file (``.npz``, or a ``.pkl`` without chumpy).

    The result is cached per file (path, size and modification time), so a batch of
    thousands of clips reads the model once per process.

    Raises
    ------
    FormatError
        Naming the file and the array, for a missing or malformed array, a regressor whose
        joint count is not one of the family's (24, 52, 55), a ``kintree_table`` that is not
        the family's tree, or a pickle holding anything but arrays.
    """
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise FormatError(f"cannot read body model: {exc.strerror or exc}", path=p) from None
    return _load_cached(os.path.abspath(p), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, size: int, mtime_ns: int) -> BodyModel:
    del size, mtime_ns  # in the key only: a changed file is read again
    suffix = Path(path).suffix.lower()
    if suffix == ".npz":
        arrays = _npz_arrays(path)
    elif suffix == ".pkl":
        arrays = _pkl_arrays(path)
    else:
        raise FormatError(f"unknown body model type {suffix or '(no suffix)'!r}; expected .npz or .pkl", path=path)
    return _body_model(path, arrays)


_NEEDED = ("v_template", "shapedirs", "J_regressor")


def _npz_arrays(path: str) -> dict[str, np.ndarray]:
    with open_npz(path, "an SMPL-family body model (.npz)") as npz:
        out = {name: npz.array(name) for name in _NEEDED}
        if "kintree_table" in npz:
            out["kintree_table"] = npz.array("kintree_table")
    return out


# What the model pickler may build: arrays, dtypes, scalars, SciPy sparse matrices and the
# plain containers of their state. Anything else (chumpy's Ch, a callable smuggled in with
# __reduce__) is refused before it is constructed.
_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("copyreg", "_reconstructor"),
    ("builtins", "object"),
    ("_codecs", "encode"),  # how protocol 2 stores bytes (an array's data): text to bytes, nothing else
}
_MULTIARRAY = "numpy._core.multiarray" if importlib.util.find_spec("numpy._core") else "numpy.core.multiarray"
_SPARSE = {"csc_matrix", "csr_matrix", "coo_matrix"}


class _ArrayUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if (module, name) in _ALLOWED:
            if module.startswith("numpy.") and name in ("_reconstruct", "scalar"):
                # numpy.core is numpy._core since NumPy 2 (the old name warns): take it from there
                return getattr(importlib.import_module(_MULTIARRAY), name)
            return super().find_class(module, name)
        if module.split(".")[0] == "scipy" and module.startswith("scipy.sparse") and name in _SPARSE:
            import scipy.sparse

            return getattr(scipy.sparse, name)
        raise pickle.UnpicklingError(f"{module}.{name}")


def _pkl_arrays(path: str) -> dict[str, np.ndarray]:
    data = read_regular_file(path, "an SMPL-family body model (.pkl)")
    try:
        obj = _ArrayUnpickler(io.BytesIO(data), encoding="latin1").load()
    except pickle.UnpicklingError as exc:
        what = str(exc)
        if what.startswith("chumpy"):
            why = (
                f"holds chumpy objects ({what}), which keyposes does not load; convert the model to .npz "
                "(its v_template, shapedirs, J_regressor and kintree_table as arrays) where chumpy is installed"
            )
        else:
            why = f"holds a {what} object: keyposes unpickles only NumPy arrays and SciPy sparse matrices"
        raise FormatError(why, path=path) from None
    except Exception as exc:  # a damaged pickle fails in many ways; none of them is the user's bug to debug
        raise FormatError(f"is not a readable model pickle ({type(exc).__name__}: {exc})", path=path) from None
    if not isinstance(obj, dict):
        raise FormatError(f"holds a {type(obj).__name__}, expected a dict of the model's arrays", path=path)
    out = {}
    for name in (*_NEEDED, "kintree_table"):
        if name not in obj:
            if name == "kintree_table":
                continue
            raise FormatError(f"array {name!r}: missing", path=path)
        value = obj[name]
        if hasattr(value, "toarray"):
            value = value.toarray()
        if not isinstance(value, np.ndarray):
            raise FormatError(f"array {name!r}: is a {type(value).__name__}, expected an array", path=path)
        out[name] = value
    return out


def _numeric(path: str, name: str, a: np.ndarray, ndim: int) -> np.ndarray:
    if a.dtype.kind not in "fiu" or a.ndim != ndim:
        raise FormatError(
            f"array {name!r}: has shape {a.shape} and dtype {a.dtype}, expected a {ndim}-D array of numbers", path=path
        )
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise FormatError(f"array {name!r}: holds values that are not finite", path=path)
    return a


def _body_model(path: str, arrays: dict[str, np.ndarray]) -> BodyModel:
    v = _numeric(path, "v_template", arrays["v_template"], 2)
    dirs = arrays["shapedirs"]
    if dirs.ndim == 2 and v.ndim == 2:  # one shape direction saved without its last axis
        dirs = dirs[:, :, None]
    dirs = _numeric(path, "shapedirs", dirs, 3)
    reg = _numeric(path, "J_regressor", arrays["J_regressor"], 2)
    n_v = v.shape[0]
    if v.shape != (n_v, 3) or n_v == 0:
        raise FormatError(f"array 'v_template': has shape {v.shape}, expected (n_vertices, 3)", path=path)
    if dirs.shape[:2] != (n_v, 3):
        raise FormatError(f"array 'shapedirs': has shape {dirs.shape}, expected ({n_v}, 3, n_shape)", path=path)
    if reg.shape[1] != n_v:
        raise FormatError(f"array 'J_regressor': has shape {reg.shape}, expected (n_joints, {n_v})", path=path)
    layout = layout_of_joints(reg.shape[0])
    if layout is None:
        raise FormatError(
            f"array 'J_regressor': regresses {reg.shape[0]} joints; SMPL has 24, SMPL+H 52, SMPL-X 55", path=path
        )
    if "kintree_table" in arrays:
        kin = arrays["kintree_table"]
        if kin.dtype.kind not in "iuf" or kin.shape != (2, layout.n_joints):
            raise FormatError(
                f"array 'kintree_table': has shape {kin.shape}, expected (2, {layout.n_joints})", path=path
            )
        parents = np.array(kin[0], dtype=np.float64)
        parents[0] = -1  # the root's entry is -1 or 2**32 - 1 depending on who saved it
        if not np.array_equal(parents, layout.parents):
            raise FormatError(f"array 'kintree_table': is not the {layout.name} joint tree", path=path)
    with np.errstate(all="ignore"):  # values near the float limit: refused just below
        joints = reg @ v
        joint_dirs = np.tensordot(reg, dirs, axes=(1, 0))  # (J, 3, S)
    if not (np.isfinite(joints).all() and np.isfinite(joint_dirs).all()):
        raise FormatError(
            "array 'J_regressor': regresses joints that are not finite numbers (values too large)", path=path
        )
    if np.abs(joints).max() > MAX_CM / 100.0:
        raise FormatError(f"array 'v_template': gives joints past {MAX_CM:g} cm", path=path)
    joints.setflags(write=False)
    joint_dirs.setflags(write=False)
    return BodyModel(path=path, layout=layout, joints_template=joints, joint_dirs=joint_dirs)
