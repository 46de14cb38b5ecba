"""The FBX reader (keyposes.io.fbx): the test files of tests/data/fbx, errors, the child process.

Agreement with Blender's importer is in tests/blender/test_fbx_blender_reference.py; these
tests need only the extra ``fbx`` (pufbx) and skip without it, with that reason.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from keyposes.errors import FormatError, MissingExtraError
from keyposes.io import _fbx_container, fbx, read
from keyposes.kinematics import joint_positions

DATA = REPO / "tests" / "data" / "fbx"
needs_engine = pytest.mark.skipif(not fbx.engine_available(), reason="the extra fbx (pufbx) is not installed")

# file -> (fps, frames, joints, up axis in the file, take chosen); from ../shared/FBX.md and the files
EXPECTED = {
    "ufbx_maya_kenney_character_7700_binary.fbx": (24.0, 21, 58, "+Y", "Take 001"),
    "ufbx_max_transformed_skin_7500_ascii.fbx": (30.0, 101, 5, "+Z", "Take 001"),
    "ufbx_max_transformed_skin_6100_ascii.fbx": (30.0, 101, 5, "+Z", "Take 001"),
    "ufbx_max7_skin_5000_binary.fbx": (30.0, 21, 4, "+Y", "Take 001"),
    "ufbx_maya_axes_anim_7700_ascii.fbx": (24.0, 21, 4, "+Y", "Take 001"),
    "assimp_animation_with_skeleton.fbx": (24.0, 21, 16, "+Y", "Armature|ArmatureAction"),
    "assimp_huesitos.fbx": (25.0, 40, 11, "+Y", "Armature|Action"),
    "blender_02_01_keys_optimal.fbx": (120.00047922325778, 344, 38, "+Y", "02_01|02_01"),
}
# the key frames the sparse Blender file was cut to (tests/data/fbx/SOURCES.md)
OPTIMAL_KEYS = [
    0,
    1,
    10,
    22,
    30,
    41,
    58,
    67,
    79,
    91,
    99,
    109,
    124,
    133,
    144,
    156,
    164,
    174,
    190,
    199,
    211,
    223,
    231,
    241,
    255,
    264,
    272,
    282,
    291,
    299,
    309,
    325,
    332,
    343,
]


def test_every_test_file_is_listed_with_its_source():
    sources = (DATA / "SOURCES.md").read_text()
    for f in sorted(DATA.glob("*.fbx")):
        assert f.name in EXPECTED and f"`{f.name}`" in sources


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_settings_are_read_by_keyposes_itself(name):
    fps, _, _, up, _ = EXPECTED[name]
    s = fbx.fbx_settings(DATA / name)
    assert s.fps == pytest.approx(fps, rel=1e-12)
    assert s.up_axis == up
    assert s.unit_scale == 1.0
    assert s.binary == ("binary" in name or name.startswith(("assimp", "blender")))


@needs_engine
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_test_file_reads_with_its_rate_frames_joints_and_take(name):
    fps, frames, joints, up, take = EXPECTED[name]
    m = read(DATA / name)
    assert (m.format, m.n_frames, m.skeleton.n_joints, m.meta["take"]) == ("fbx", frames, joints, take)
    assert m.fps == pytest.approx(fps, rel=1e-12)
    assert m.cm_per_unit == 1.0 and m.length_unit == "cm"
    assert m.meta["axes"].startswith(f"up {up}")
    assert np.isfinite(m.values).all()
    # the rotation channels are in each bone's own order, and roots carry positions
    for j, chans in enumerate(m.skeleton.channels):
        assert len([c for c in chans if c.endswith("rotation")]) == 3
        if m.skeleton.parents[j] < 0:
            assert chans[:3] == ("Xposition", "Yposition", "Zposition")


@needs_engine
def test_fbx_61_equals_its_75_twin():
    """The same 3ds Max scene in FBX 6.1 and 7.5 ASCII (Z up, cubic keys): ufbx differs by 0.008 cm."""
    a = read(DATA / "ufbx_max_transformed_skin_6100_ascii.fbx")
    b = read(DATA / "ufbx_max_transformed_skin_7500_ascii.fbx")
    assert a.skeleton.names == b.skeleton.names
    d = np.linalg.norm(joint_positions(a) - joint_positions(b), axis=-1)
    assert d.max() < 0.01
    # and the clip moves: cubic keys between two keys per curve, 101 frames
    assert np.ptp(joint_positions(a), axis=0).max() > 10


@needs_engine
def test_sparse_blender_keys_give_the_bvh_at_the_keys(sample_motion):
    """Blender's export of the bundled walk, cut to 34 keys: at the keys the BVH's positions come back."""
    m = read(DATA / "blender_02_01_keys_optimal.fbx")
    bvh = joint_positions(sample_motion) * sample_motion.cm_per_unit
    idx = [m.skeleton.names.index(n) for n in sample_motion.skeleton.names]
    got = (joint_positions(m) * m.cm_per_unit)[:, idx]
    d = np.linalg.norm(got - bvh, axis=-1)
    assert d[OPTIMAL_KEYS].max() < 0.001
    assert d.max() > 1.0  # between keys FBX interpolates Euler channels: not the BVH (2.003 cm)


def test_key_times_of_the_sparse_file():
    times = fbx.fbx_key_times(DATA / "blender_02_01_keys_optimal.fbx")
    fps = EXPECTED["blender_02_01_keys_optimal.fbx"][0]
    assert set(times["Hips"]) == {"Lcl Translation", "Lcl Rotation", "Lcl Scaling"}
    for per in times.values():
        for t in per.values():
            assert np.array_equal(np.round(t * fps).astype(int), OPTIMAL_KEYS)


@needs_engine
def test_takes_are_listed_and_chosen_by_name():
    path = DATA / "ufbx_max7_skin_5000_binary.fbx"
    takes = fbx.fbx_takes(path)
    assert [(t["name"], t["frames"]) for t in takes] == [("Take 001", 21), ("(internal)", 1)]
    static = read(path, take="(internal)")
    assert static.n_frames == 1 and static.meta["take"] == "(internal)"
    with pytest.raises(FormatError, match=r"no take named 'nope'; the file's takes: 'Take 001', '\(internal\)'"):
        read(path, take="nope")


@needs_engine
def test_length_unit_override():
    m = read(DATA / "assimp_huesitos.fbx", length_unit="m")
    assert (m.length_unit, m.cm_per_unit) == ("m", 100.0)


TINY = """; FBX 7.5.0 project file
FBXHeaderExtension:  {
	FBXVersion: 7500
}
GlobalSettings:  {
	Properties70:  {
		P: "TimeMode", "enum", "", "",6
	}
}
Objects:  {
	Model: 100, "Model::Hips", "%s" {
		Properties70:  {
			P: "Lcl Translation", "Lcl Translation", "", "A",0,90,0
		}
	}
	NodeAttribute: 200, "NodeAttribute::", "%s" {
		TypeFlags: "Skeleton"
	}
}
Connections:  {
	C: "OO",100,0
	C: "OO",200,100
}
"""


@needs_engine
def test_no_skeleton_and_no_animation_are_one_line_each(tmp_path):
    bones = tmp_path / "static.fbx"
    bones.write_text(TINY % ("LimbNode", "LimbNode"))
    with pytest.raises(FormatError, match=r"static.fbx: no skeleton animation: no take animates the 1 bones"):
        read(bones)
    empty = tmp_path / "nulls.fbx"
    empty.write_text(TINY % ("Null", "Null"))
    with pytest.raises(FormatError, match=r"nulls.fbx: no skeleton: the file has no bones"):
        read(empty)


@pytest.mark.parametrize(
    "data, message",
    [
        (b"", "empty file"),
        (b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00" + b"\x05" * 20, "at byte"),
        (b"\x00\x01\x02 not fbx", "at byte 0: not an FBX file"),
        (b"FBXHeaderExtension:  {\n\tFBXVersion: 7500\n", ":3: not a readable FBX file: file ends inside"),
    ],
)
def test_malformed_files_are_one_line_errors(tmp_path, data, message):
    p = tmp_path / "bad.fbx"
    p.write_bytes(data)
    with pytest.raises(FormatError) as err:
        read(p)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_truncated_binary_file_names_the_byte(tmp_path):
    data = (DATA / "ufbx_max7_skin_5000_binary.fbx").read_bytes()
    p = tmp_path / "cut.fbx"
    p.write_bytes(data[:30000])
    with pytest.raises(FormatError, match=r"cut.fbx: not a readable FBX file at byte \d+: "):
        read(p)


def test_container_refuses_deep_nesting():
    text = b"A: {\n" * 300 + b"}\n" * 300
    with pytest.raises(_fbx_container.ContainerError, match="nested more than 256 deep"):
        _fbx_container.parse(text)


def test_missing_extra_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(fbx, "engine_available", lambda: False)
    with pytest.raises(MissingExtraError) as err:
        read(DATA / "assimp_huesitos.fbx")
    assert str(err.value) == "reading FBX needs the ufbx reader (the pufbx package): pip install 'keyposes[fbx]'"


def test_missing_extra_from_the_command_line(tmp_path):
    """The CLI's line, in a fresh interpreter where pufbx cannot be imported."""
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text(
        "import importlib.abc, sys\n"
        "class Hide(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pufbx' or name.startswith('pufbx.'):\n"
        "            raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, Hide())\n"
    )
    env = {"PYTHONPATH": f"{hide}:{REPO / 'src'}", "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-m", "keyposes", "info", str(DATA / "assimp_huesitos.fbx")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1].endswith("pip install 'keyposes[fbx]'")
    assert "Traceback" not in out.stderr


class _CrashingEngine(fbx.EngineProcess):
    """A child that dies of SIGSEGV on its first request, as a crashing C library would."""

    crashes = 1

    def _start(self):
        if self.crashes:
            self.crashes -= 1
            return subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    "import os, signal, sys; sys.stdin.buffer.read(8); os.kill(os.getpid(), signal.SIGSEGV)",
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
            )
        return super()._start()


@needs_engine
def test_a_crash_in_the_compiled_reader_is_a_format_error_and_the_next_read_works(monkeypatch):
    engine = _CrashingEngine()
    monkeypatch.setattr(fbx, "_engine", engine)
    path = DATA / "assimp_huesitos.fbx"
    try:
        with pytest.raises(
            FormatError,
            match=r"assimp_huesitos.fbx: the compiled FBX reader \(ufbx\) crashed "
            r"\(SIGSEGV\)",
        ):
            read(path)
        assert read(path).n_frames == 40  # a fresh child
    finally:
        engine.close()


@needs_engine
def test_one_child_serves_many_reads():
    fbx.warm_up()
    child = fbx._engine._proc
    assert child is not None and child.poll() is None  # started and ready before any file
    before = child
    read(DATA / "assimp_huesitos.fbx")
    read(DATA / "ufbx_max7_skin_5000_binary.fbx")
    assert child is not None and fbx._engine._proc is child and (before is None or before is child)


def test_fbx_is_a_read_suffix():
    from keyposes.io import READ_SUFFIXES

    assert ".fbx" in READ_SUFFIXES


@needs_engine
def test_fuzz_short_run_finds_only_clean_reads_and_format_errors():
    """A fixed-seed run of the reader fuzz harness on the FBX seeds (the long run: docs/reliability.md)."""
    sys.path.insert(0, str(REPO / "tools"))
    import fuzz_readers

    summary = fuzz_readers.run(["fbx"], cases=200, seed=11, jobs=2, timeout=60, memory_mb=2048)["fbx"]
    assert summary["seeds"] >= 5
    assert summary["clean"] + summary["format_error"] == 200, summary["samples"]
    assert summary["clean"] > 0
