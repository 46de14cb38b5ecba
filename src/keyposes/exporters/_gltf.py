"""glTF 2.0 (``.glb``, ``.gltf``) writing with pygltflib.

What is written (see ``docs/export.md``):

* Skeletal clips: one node per joint, in a hierarchy as in the file, each with its rest
  ``OFFSET`` as ``translation`` (metres), plus one leaf node per ``End Site`` (named
  ``<joint>_end``) so importers can give the last bones a length. Every joint and end node is
  a joint of one skin (inverse bind matrices of the rest pose), which is what makes importers
  such as Blender's build an armature; no mesh is written, so an engine that draws only meshes
  shows nothing until one is bound.
* One animation: a single input accessor holding only the key times (seconds from the first
  key), a rotation sampler (unit quaternions, x y z w, sign-continuous) for every joint with
  rotation channels, and a translation sampler for every joint with position channels (the
  root, or every joint in files that give each joint a translation). ``LINEAR`` or
  ``CUBICSPLINE`` (in-tangent, value, out-tangent per key).
* Marker clips (C3D): one node per marker under a ``markers`` node, each with a translation
  sampler; no skeleton.
* The frame rate, the source and the file frame numbers of the keys in
  ``scenes[0].extras.keyposes`` (and the same on the animation), so that an importer can set
  the scene's rate before placing keys.

The binary buffer is laid out by hand (little-endian float32, 4-byte aligned) because
pygltflib writes whatever it is given and offers no accessor builder.
"""

from __future__ import annotations

import base64

import numpy as np

from keyposes.exporters._pose import KeyPoses, MarkerKeys
from keyposes.exporters._tangents import fit_tangents

__all__ = ["skeleton_gltf", "markers_gltf", "gltf_bytes"]

_FLOAT = 5126  # GL_FLOAT


class _Blob:
    """Accessors appended into one binary buffer."""

    def __init__(self, pygltflib) -> None:
        self.g = pygltflib
        self.data = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, array, gl_type: str, *, minmax: bool = False) -> int:
        a = np.ascontiguousarray(array, dtype="<f4")
        while len(self.data) % 4:
            self.data.append(0)
        offset = len(self.data)
        self.data.extend(a.tobytes())
        self.views.append(self.g.BufferView(buffer=0, byteOffset=offset, byteLength=a.nbytes))
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[gl_type]
        flat = a.reshape(-1, width)
        acc = self.g.Accessor(bufferView=len(self.views) - 1, componentType=_FLOAT, count=flat.shape[0], type=gl_type)
        if minmax:  # required on animation inputs; float32 values as stored
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _sampler_output(blob: _Blob, values, frames, key_rows, frame_time, gl_type, interpolation):
    """Output accessor: values (n_keys, C); for cubic, [in, value, out] per key."""
    if interpolation == "linear":
        return blob.add(values, gl_type)
    in_t, out_t = fit_tangents(key_rows, frames, frame_time)
    out = np.stack([in_t, values, out_t], axis=1)  # (n_keys, 3, C)
    return blob.add(out, gl_type)


def _extras(meta: dict) -> dict:
    return {"keyposes": meta}


def _finish(g, blob: _Blob, nodes, scene_nodes, animation, meta, skins=()):
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator=f"keyposes {meta.get('keyposes_version', '')}".strip()),
        scene=0,
        scenes=[g.Scene(name=meta.get("name") or "keyposes", nodes=list(scene_nodes), extras=_extras(meta))],
        nodes=nodes,
        skins=list(skins),
        animations=[animation],
        accessors=blob.accessors,
        bufferViews=blob.views,
        buffers=[g.Buffer(byteLength=len(blob.data))],
    )
    gltf.set_binary_blob(bytes(blob.data))
    return gltf


def skeleton_gltf(kp: KeyPoses, *, interpolation: str, meta: dict):
    """A :class:`pygltflib.GLTF2` holding the skeleton and one animation of the key poses."""
    import pygltflib as g

    n = len(kp.names)
    blob = _Blob(g)
    children: list[list[int]] = [[] for _ in range(n + len(kp.end_sites))]
    for j, p in enumerate(kp.parents):
        if p >= 0:
            children[p].append(j)
    for e, (j, _) in enumerate(kp.end_sites):
        children[j].append(n + e)
    nodes = []
    for j in range(n):
        nodes.append(
            g.Node(
                name=kp.names[j], translation=[float(x) for x in kp.rest_translations[j]], children=children[j] or []
            )
        )
    end_names = []
    taken = set(kp.names)
    for j, off in kp.end_sites:
        name, i = f"{kp.names[j]}_end", 2
        while name in taken:
            name, i = f"{kp.names[j]}_end_{i}", i + 1
        taken.add(name)
        end_names.append(name)
        nodes.append(g.Node(name=name, translation=[float(x) for x in off]))

    # inverse bind matrices of the rest pose: rest rotations are the identity, so each is
    # a translation by minus the joint's rest position (column-major, as glTF stores them)
    rest = np.zeros((len(nodes), 3))
    for j, p in enumerate(kp.parents):
        rest[j] = kp.rest_translations[j] + (rest[p] if p >= 0 else 0.0)
    for e, (j, off) in enumerate(kp.end_sites):
        rest[n + e] = rest[j] + off
    ibm = np.tile(np.eye(4), (len(nodes), 1, 1))
    ibm[:, :3, 3] = -rest
    ibm_acc = blob.add(np.transpose(ibm, (0, 2, 1)), "MAT4")
    roots = [j for j in range(n) if kp.parents[j] < 0]
    skin = g.Skin(
        name=meta.get("name") or "skeleton",
        joints=list(range(len(nodes))),
        inverseBindMatrices=ibm_acc,
        skeleton=roots[0] if len(roots) == 1 else None,
    )

    times = blob.add(kp.times, "SCALAR", minmax=True)
    mode = "LINEAR" if interpolation == "linear" else "CUBICSPLINE"
    samplers, channels = [], []
    rows = kp.key_rows
    n_span = kp.n_span
    for j in range(n):
        if kp.rotates[j]:
            # glTF stores x, y, z, w; keyposes works in w, x, y, z
            vals = kp.rotations[:, j][:, [1, 2, 3, 0]]
            frames = kp.frame_rotations[:, j][:, [1, 2, 3, 0]]
            out = _sampler_output(blob, vals, frames.reshape(n_span, 4), rows, kp.frame_time, "VEC4", interpolation)
            samplers.append(g.AnimationSampler(input=times, output=out, interpolation=mode))
            channels.append(
                g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=j, path="rotation"))
            )
        if kp.translates[j]:
            out = _sampler_output(
                blob, kp.translations[:, j], kp.frame_translations[:, j], rows, kp.frame_time, "VEC3", interpolation
            )
            samplers.append(g.AnimationSampler(input=times, output=out, interpolation=mode))
            channels.append(
                g.AnimationChannel(
                    sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=j, path="translation")
                )
            )
    animation = g.Animation(name=meta.get("name") or "keys", samplers=samplers, channels=channels, extras=_extras(meta))
    return _finish(g, blob, nodes, roots, animation, meta, skins=[skin])


def markers_gltf(mk: MarkerKeys, *, interpolation: str, meta: dict):
    """A :class:`pygltflib.GLTF2` with one animated node per marker (no skeleton)."""
    import pygltflib as g

    blob = _Blob(g)
    present = [i for i in range(len(mk.names)) if mk.present[i]]
    nodes = [g.Node(name="markers", children=[1 + i for i in range(len(present))])]
    times = blob.add(mk.times, "SCALAR", minmax=True)
    mode = "LINEAR" if interpolation == "linear" else "CUBICSPLINE"
    samplers, channels = [], []
    rows = mk.keys - mk.keys[0]
    for i in present:
        nodes.append(g.Node(name=mk.names[i], translation=[float(x) for x in mk.positions[0, i]]))
        out = _sampler_output(
            blob, mk.positions[:, i], mk.frame_positions[:, i], rows, mk.frame_time, "VEC3", interpolation
        )
        samplers.append(g.AnimationSampler(input=times, output=out, interpolation=mode))
        channels.append(
            g.AnimationChannel(
                sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=len(nodes) - 1, path="translation")
            )
        )
    meta = dict(meta)
    absent = [mk.names[i] for i in range(len(mk.names)) if not mk.present[i]]
    if absent:
        meta["markers_without_samples"] = absent
    animation = g.Animation(name=meta.get("name") or "keys", samplers=samplers, channels=channels, extras=_extras(meta))
    return _finish(g, blob, nodes, [0], animation, meta)


def gltf_bytes(gltf, suffix: str) -> bytes:
    """The file's bytes: binary glTF for ``.glb``, JSON with the buffer as a data URI for ``.gltf``."""
    if suffix == ".glb":
        return b"".join(gltf.save_to_bytes())
    data = gltf.binary_blob()
    gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    gltf.destroy_binary_blob()
    return gltf.to_json(indent=1).encode("utf-8")
