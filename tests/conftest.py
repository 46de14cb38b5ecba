"""Shared fixtures. Tests that need ``../shared/data`` skip cleanly when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
SAMPLE = REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; skips the test where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"{SHARED_DATA} is absent (only CI and developers have it)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def sample_bvh() -> Path:
    """The bundled sample clip (CMU 02_01, walk, 344 frames with the T-pose first)."""
    return SAMPLE


def shared_bvh_files() -> list[Path]:
    """Every BVH file in ``../shared/data`` (empty when it is absent), for parametrising."""
    return sorted(SHARED_DATA.rglob("*.bvh")) if SHARED_DATA.is_dir() else []


@pytest.fixture(scope="session")
def sample_motion(sample_bvh):
    """The sample clip as read (a frozen Motion: safe to share)."""
    from keyposes.io import read

    return read(sample_bvh)


@pytest.fixture(scope="session")
def sample_clip(sample_motion):
    """The frames used of the sample clip (the T-pose first frame left out)."""
    from keyposes.features import make_clip

    return make_clip(sample_motion)


@pytest.fixture(scope="session")
def blender_addon(tmp_path_factory):
    """The Blender extension built by ``tools/build_blender_addon.py``, installed into a
    throw-away extension repository and enabled (once per session: Blender keeps one copy of an
    extension); removed afterwards. Needs ``bpy`` (the Blender venv of ``.ci/run``)."""
    bpy = pytest.importorskip("bpy")
    import sys

    sys.path.insert(0, str(REPO / "tools"))
    import build_blender_addon

    zip_path = build_blender_addon.build(tmp_path_factory.mktemp("dist") / "keyposes_reduce.zip")
    repo_dir = tmp_path_factory.mktemp("extensions")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.extension_repo_add(
        name="keyposes_test", type="LOCAL", custom_directory=str(repo_dir), use_custom_directory=True
    )
    repos = bpy.context.preferences.extensions.repos
    module = next(r.module for r in repos if r.name == "keyposes_test")
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo=module, enable_on_install=True)
    assert hasattr(bpy.ops.keyposes, "reduce_to_key_poses") and hasattr(bpy.ops.keyposes, "import_key_poses")
    yield module
    # gone already when a later test reset Blender's preferences (read_factory_settings)
    repos = list(bpy.context.preferences.extensions.repos)
    index = next((i for i, r in enumerate(repos) if r.name == "keyposes_test"), None)
    if index is not None:
        bpy.ops.preferences.extension_repo_remove(index=index, remove_files=True)
