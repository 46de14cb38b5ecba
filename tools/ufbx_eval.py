"""Read an FBX file with ufbx (through its binding ``pufbx``) and play it as ufbx evaluates FBX.

Used by ``tests/export/test_export_fbx.py`` and ``benchmarks/export_fbx.py`` to check keyposes'
FBX export in the reference FBX engine (``../shared/FBX.md``). Needs ``pufbx`` (no wheels on
PyPI: ``pip install pufbx`` compiles it).

pufbx facts these helpers account for (pufbx 0.1.0):

* Its objects and arrays point into the scene and die with it: everything is copied out
  before :func:`read` returns.
* It exposes no curve-to-node connections, no GlobalSettings and no evaluation, only
  ``bake_anim``: ``no_resample_rotation=True`` gives each node's local rotation at the
  curves' own key times, and a resample at the clip's rate gives the rotation FBX plays at
  every frame (each Euler curve interpolated, then composed), provided two defaults of ufbx
  are lifted: ``max_keyframe_segments`` (32 samples per key interval at most) and
  ``minimum_sample_rate`` (19.5: key intervals shorter than 1/19.5 s are taken for an
  exporter's bake and not resampled, their rotation then blended as quaternions, which is not
  what FBX plays between Euler keys).
* ``Node.rotation_order`` warns that its enum class is not importable; the value is right.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["FBX_ORDERS", "read", "world_positions_cm"]

#: ufbx's rotation order enum, by FBX's name (the axis applied first comes first).
FBX_ORDERS = ("XYZ", "XZY", "YZX", "YXZ", "ZXY", "ZYX")


def read(path, fps: float, names) -> dict:
    """What ufbx finds in an FBX file with one take: nodes, curves, local TRS at keys and frames.

    Parameters
    ----------
    path : path-like
    fps : float
        Rate to resample at (the clip's).
    names : sequence of str
        Every node of the file, parents first: the order of the returned arrays (ufbx lists
        nodes in an order of its own).

    Returns
    -------
    dict
        ``parents`` (n_nodes,), ``bone`` (bool per node), ``orders`` (FBX names),
        ``stack_times`` (begin, end seconds), ``curves`` (each curve's keyframes: ``time``
        seconds, ``value``, ``interpolation`` 2 = linear), ``at_keys`` and ``every`` (per
        animated node: rotation times, rotations (n, 4) w x y z, translation times,
        translations (n, 3) in file units), ``rest_t`` (n_nodes, 3), ``rest_q`` (n_nodes, 4).
    """
    import pufbx
    from pufbx.animation.bake_anim import bake_anim

    scene = pufbx.load_fbx(str(path))
    by_name = {scene.nodes[i].name: scene.nodes[i] for i in range(1, scene.num_nodes)}  # 0 is the scene's root
    if sorted(by_name) != sorted(names) or len(by_name) != scene.num_nodes - 1:
        raise ValueError(f"{path}: ufbx finds the nodes {sorted(by_name)}, expected {sorted(names)}")
    nodes = [by_name[name] for name in names]
    index = {n.typed_id: i for i, n in enumerate(nodes)}
    stacks = [scene.anim_stacks[i] for i in range(scene.num_anim_stacks)]
    if len(stacks) != 1:
        raise ValueError(f"{path}: {len(stacks)} takes, expected one")

    def local(bake):
        out = {}
        for bn in bake.modified_nodes:
            r, t = bn.rotation_keys, bn.translation_keys
            out[index[bn.typed_id]] = (
                r["time"].copy(),
                np.stack([r["value"][c] for c in "wxyz"], axis=-1),
                t["time"].copy(),
                np.stack([t["value"][c] for c in "xyz"], axis=-1),
            )
        return out

    anim = stacks[0].anim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        orders = [FBX_ORDERS[int(n.rotation_order)] for n in nodes]
    return {
        "parents": np.array([index.get(n.parent.typed_id, -1) for n in nodes]),
        "bone": [n.bone is not None for n in nodes],
        "orders": orders,
        "stack_times": (float(stacks[0].time_begin), float(stacks[0].time_end)),
        "curves": [scene.anim_curves[i].get_keyframes().copy() for i in range(scene.num_anim_curves)],
        "at_keys": local(bake_anim(scene, anim, resample_rate=fps, no_resample_rotation=True)),
        "every": local(
            bake_anim(scene, anim, resample_rate=fps, max_keyframe_segments=1_000_000, minimum_sample_rate=1e9)
        ),
        "rest_t": np.array([n.local_transform.translation.as_list() for n in nodes]),
        "rest_q": np.array(
            [
                [
                    n.local_transform.rotation.w,
                    n.local_transform.rotation.x,
                    n.local_transform.rotation.y,
                    n.local_transform.rotation.z,
                ]
                for n in nodes
            ]
        ),
    }


def world_positions_cm(u: dict, times) -> np.ndarray:
    """World positions of every node at ``times`` (seconds) from ufbx's every-frame bake.

    Returns
    -------
    ndarray of shape (n_times, n_nodes, 3)
        In the file's length unit (centimetres for keyposes' FBX), composed by plain forward
        kinematics (keyposes' FBX has no pivots, pre-rotations or scale).
    """
    from keyposes.rotations import quat_mul, quat_rotate

    times = np.asarray(times, dtype=np.float64)
    q = np.tile(u["rest_q"], (len(times), 1, 1))
    t = np.tile(u["rest_t"], (len(times), 1, 1))
    for j, (rt, rv, tt, tv) in u["every"].items():
        q[:, j] = np.stack([np.interp(times, rt, rv[:, c]) for c in range(4)], axis=-1)
        t[:, j] = np.stack([np.interp(times, tt, tv[:, c]) for c in range(3)], axis=-1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    wq, wp = np.empty_like(q), np.empty_like(t)
    for j, p in enumerate(u["parents"]):  # parents come first
        if p < 0:
            wq[:, j], wp[:, j] = q[:, j], t[:, j]
        else:
            wq[:, j] = quat_mul(wq[:, p], q[:, j])
            wp[:, j] = wp[:, p] + quat_rotate(wq[:, p], t[:, j])
    return wp
