"""USD (``.usda``, ``.usdc``, ``.usdz``) writing with usd-core (``pxr``).

The stage holds a ``SkelRoot`` with a ``Skeleton`` (every joint plus one leaf joint per
``End Site``, rest and bind transforms of the file's rest pose) and a ``SkelAnimation`` bound
to it whose ``rotations`` and ``translations`` have time samples at the keys only. Time codes
are frames from the first key, and ``timeCodesPerSecond = framesPerSecond`` = the clip's
rate, so time code ``k - keys[0]`` is the key's time in seconds times the rate. The stage is
Y-up (as BVH conventionally is; axes are not changed) with ``metersPerUnit = 1``, the
lengths converted to metres. USD interpolates time samples linearly, quaternions by slerp,
so the stage plays keyposes' slerp rebuild; it has no cubic time samples, hence no
``cubic`` here. The keyposes metadata is in the root layer's ``customLayerData``.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from keyposes.exporters._pose import KeyPoses, safe_names

__all__ = ["usd_stage", "usd_bytes"]


def _matrix(translation) -> object:
    from pxr import Gf

    m = Gf.Matrix4d(1.0)
    m.SetTranslateOnly(Gf.Vec3d(*map(float, translation)))
    return m


def usd_stage(kp: KeyPoses, *, meta: dict, end_joints: bool = False):
    """An in-memory :class:`pxr.Usd.Stage` with the skeleton and the key-pose animation.

    ``end_joints``: also write a leaf joint per ``End Site`` (``<joint>_end``), which importers
    turn into bones and F-curves of their own (Blender: 38 bones and 380 F-curves on a CMU clip
    instead of 31 and 310). By default the skeleton holds the file's joints only.
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    fps = 1.0 / kp.frame_time
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    rows = kp.key_rows
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(rows[-1]))
    layer_data = {k: v for k, v in meta.items() if v is not None and k != "keys"}
    layer_data["keys"] = Vt.IntArray([int(k) for k in meta["keys"]])
    stage.GetRootLayer().customLayerData = {"keyposes": layer_data}

    root_name = safe_names([meta.get("name") or "keys"], identifier=True)[0]
    root = UsdSkel.Root.Define(stage, Sdf.Path(f"/{root_name}"))
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, root.GetPath().AppendChild("Skeleton"))

    n = len(kp.names)
    tokens = safe_names(kp.names, identifier=True)
    paths: list[str] = []
    for j in range(n):
        p = kp.parents[j]
        paths.append(tokens[j] if p < 0 else f"{paths[p]}/{tokens[j]}")
    end_sites = kp.end_sites if end_joints else ()
    end_tokens = safe_names([f"{tokens[j]}_end" for j, _ in end_sites], identifier=True)
    all_paths = paths + [f"{paths[j]}/{t}" for (j, _), t in zip(end_sites, end_tokens, strict=True)]
    local = list(kp.rest_translations) + [off for _, off in end_sites]
    world = np.zeros((len(all_paths), 3))
    for j, p in enumerate(kp.parents):
        world[j] = kp.rest_translations[j] + (world[p] if p >= 0 else 0.0)
    for e, (j, off) in enumerate(end_sites):
        world[n + e] = world[j] + off
    skel.CreateJointsAttr(Vt.TokenArray(all_paths))
    skel.CreateJointNamesAttr(Vt.TokenArray(list(kp.names) + [f"{kp.names[j]}_end" for j, _ in end_sites]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_matrix(t) for t in local]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_matrix(t) for t in world]))

    anim = UsdSkel.Animation.Define(stage, skel.GetPath().AppendChild("Animation"))
    anim.CreateJointsAttr(Vt.TokenArray(paths))
    rot_attr = anim.CreateRotationsAttr()
    tr_attr = anim.CreateTranslationsAttr()
    # one constant value, no time samples: Blender's USD importer imports no animation at all
    # from a SkelAnimation without scales (Blender 5.0, measured)
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * n))
    for i, r in enumerate(rows):
        q = kp.rotations[i]
        rot_attr.Set(
            Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for w, x, y, z in q]),
            Usd.TimeCode(float(r)),
        )
        tr_attr.Set(
            Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(kp.translations[i], dtype=np.float32)), Usd.TimeCode(float(r))
        )
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim())
    return stage


def usd_bytes(kp: KeyPoses, *, suffix: str, meta: dict, end_joints: bool = False) -> bytes:
    """The file's bytes for ``.usda`` (text), ``.usdc`` (crate) or ``.usdz`` (package)."""
    stage = usd_stage(kp, meta=meta, end_joints=end_joints)
    if suffix == ".usda":
        return stage.GetRootLayer().ExportToString().encode("utf-8")
    # crate and package writers want a file name: build them in a private folder, then the
    # caller moves the bytes into place atomically
    with tempfile.TemporaryDirectory(prefix="keyposes-usd-") as tmp:
        crate = os.path.join(tmp, f"{meta.get('name') or 'keys'}.usdc")
        stage.GetRootLayer().Export(crate)
        if suffix == ".usdc":
            with open(crate, "rb") as fh:
                return fh.read()
        from pxr import UsdUtils

        package = os.path.join(tmp, "package.usdz")
        if not UsdUtils.CreateNewUsdzPackage(crate, package):
            raise OSError(f"usd-core could not build a .usdz package from {crate}")
        with open(package, "rb") as fh:
            return fh.read()
