"""Batch under hostile names and folders: file names that are not UTF-8, links in the output
folder, clips whose record names would collide, sub-folders that cannot be read."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from c3d_bytes import build_c3d

from keyposes.cli import main

FAST = ["--method", "uniform", "--keys", "5", "--quiet"]


def batch(*args) -> int:
    return main(["batch", *map(str, args), *FAST])


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_bytes().splitlines() if line.strip()]


# --- file names that are not UTF-8 ----------------------------------------------------------


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux file names are bytes")
def test_a_file_name_that_is_not_utf8_is_written_losslessly_everywhere(tmp_path, capsys, sample_bvh):
    clips = tmp_path / "clips"
    clips.mkdir()
    raw = os.fsencode(clips) + b"/walk\xff\xfe.bvh"  # legal on Linux, not UTF-8
    with open(raw, "wb") as fh:
        fh.write(sample_bvh.read_bytes())
    out = tmp_path / "out"
    assert batch(clips, "--out", out) == 0, capsys.readouterr().err
    name = os.fsdecode(raw)  # the str Python gives that name: surrogate escapes
    manifest = json.loads((out / "manifest.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert manifest["status"] == summary["status"] == "complete" and summary["n_done"] == 1
    assert manifest["inputs"] == [name]
    (rec,) = [r for r in _lines(out / "records.jsonl") if r["status"] == "ok"]
    assert os.fsencode(rec["source"]) == raw
    # the CSV holds the name's own bytes
    rows = list(csv.reader(io.StringIO((out / "summary.csv").read_bytes().decode("utf-8", "surrogateescape"))))
    assert os.fsencode(rows[1][0]) == raw
    record = out / os.fsdecode(b"walk\xff\xfe.keys.json")
    assert os.fsencode(json.loads(record.read_text())["source"]) == raw


# --- links in the output folder -------------------------------------------------------------


def test_the_ledger_never_writes_through_a_link(tmp_path, capsys, sample_bvh):
    clips = tmp_path / "clips"
    clips.mkdir()
    clip = clips / "walk.bvh"
    shutil.copy(sample_bvh, clip)
    before = clip.read_bytes()
    out = tmp_path / "out"
    assert batch(clips, "--out", out) == 0
    capsys.readouterr()
    (out / "records.jsonl").unlink()
    (out / "records.jsonl").symlink_to(clip)  # the batch's own input
    assert batch(clips, "--out", out, "--resume") == 1
    err = capsys.readouterr().err
    assert "records.jsonl" in err and "link" in err and "Traceback" not in err
    assert clip.read_bytes() == before


def test_the_ledger_never_truncates_a_file_it_shares_with_another_name(tmp_path, capsys, sample_bvh):
    clips = tmp_path / "clips"
    clips.mkdir()
    shutil.copy(sample_bvh, clips / "walk.bvh")
    out = tmp_path / "out"
    assert batch(clips, "--out", out) == 0
    other = tmp_path / "precious.txt"
    other.write_text("not keyposes' to truncate\n")
    (out / "records.jsonl").unlink()
    os.link(other, out / "records.jsonl")  # a hard link: the same file under two names
    assert batch(clips, "--out", out, "--resume") == 0, capsys.readouterr().err
    assert other.read_text() == "not keyposes' to truncate\n"
    assert [r["status"] for r in _lines(out / "records.jsonl")] == ["resumed"]


def test_records_never_go_through_a_symlinked_folder_inside_out(tmp_path, capsys, sample_bvh):
    clips = tmp_path / "clips"
    (clips / "sub").mkdir(parents=True)
    shutil.copy(sample_bvh, clips / "top.bvh")
    shutil.copy(sample_bvh, clips / "sub" / "walk.bvh")
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "sub").symlink_to(elsewhere, target_is_directory=True)
    code = batch(clips, "--out", out)
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert list(elsewhere.iterdir()) == []  # nothing written outside --out
    summary = json.loads((out / "summary.json").read_text())
    (failed,) = summary["failed"]
    assert failed["source"].endswith("walk.bvh") and "symbolic link" in failed["error"]
    assert summary["n_done"] == 1 and (out / "top.keys.json").is_file()


# --- record names ---------------------------------------------------------------------------


def _c3d() -> bytes:
    t = np.linspace(0, 4, 60)
    pts = np.stack([np.stack([100 * np.sin(t + i), 50 * np.cos(t + i), 10 * t], axis=1) for i in range(3)], axis=1)
    return build_c3d(pts + 500)


def test_record_names_are_unique_over_the_run_and_kept_by_resume(tmp_path, capsys, sample_bvh):
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in ("a.bvh", "a.bvh.bvh", "A.bvh"):
        shutil.copy(sample_bvh, clips / name)
    (clips / "a.c3d").write_bytes(_c3d())
    out = tmp_path / "out"
    assert batch(clips, "--out", out) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_done"] == 4
    oks = [r for r in _lines(out / "records.jsonl") if r["status"] == "ok"]
    outputs = [r["output"] for r in oks]
    assert len({o.casefold() for o in outputs}) == 4  # distinct even on a case-insensitive disk
    assert sorted(Path(p).name for p in out.rglob("*.keys.json")) == sorted(Path(o).name for o in outputs)
    for r in oks:
        assert json.loads(Path(r["output"]).read_text())["source"] == r["source"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["outputs"] == {r["source"]: Path(r["output"]).relative_to(out).as_posix() for r in oks}

    # a clip added later takes a name of its own; every earlier one keeps its name and is resumed
    shutil.copy(sample_bvh, clips / "a.BVH")
    assert batch(clips, "--out", out, "--resume") == 0
    again = json.loads((out / "manifest.json").read_text())
    assert {k: again["outputs"][k] for k in manifest["outputs"]} == manifest["outputs"]
    assert len({o.casefold() for o in again["outputs"].values()}) == 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_resumed"] == 4 and summary["n_done"] == 5


# --- folders that cannot be read ------------------------------------------------------------


def _found_as(root: Path, uid: int | None, gid: int | None) -> dict:
    """``find_inputs([root])`` as files and (path, reason) pairs, as user ``uid`` (in a forked child) or as we are."""
    from keyposes.batch import find_inputs

    def listing() -> dict:
        found = find_inputs([root])
        return {"files": [str(p) for p in found.files], "skipped": [[s.path, s.reason] for s in found.skipped]}

    if uid is None:
        return listing()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop to the other user, list, report, leave without cleanup
        code = 1
        try:
            os.close(read_end)
            os.setgroups([])
            os.setgid(gid)
            os.setuid(uid)
            os.write(write_end, json.dumps(listing()).encode())
            code = 0
        finally:
            os._exit(code)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as fh:
        data = fh.read()
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    return json.loads(data)


@pytest.mark.skipif(not hasattr(os, "geteuid"), reason="POSIX permissions")
def test_an_unreadable_sub_folder_is_listed_with_its_reason(sample_bvh):
    # Permissions bind only other users than root: as root the walk runs as "nobody".
    root = Path(tempfile.mkdtemp(prefix="keyposes-unreadable-"))
    try:
        (root / "ok").mkdir()
        (root / "locked").mkdir()
        shutil.copy(sample_bvh, root / "ok" / "walk.bvh")
        shutil.copy(sample_bvh, root / "locked" / "hidden.bvh")
        for p in (root, root / "ok", root / "ok" / "walk.bvh"):
            p.chmod(0o755 if p.is_dir() else 0o644)
        (root / "locked").chmod(0o000)
        uid = gid = None
        if os.geteuid() == 0:
            import pwd

            nobody = pwd.getpwnam("nobody")
            uid, gid = nobody.pw_uid, nobody.pw_gid
        found = _found_as(root, uid, gid)
        assert found["files"] == [str(root / "ok" / "walk.bvh")]
        (locked,) = [reason for path, reason in found["skipped"] if path == str(root / "locked")]
        assert "cannot be read" in locked and "ermission" in locked
    finally:
        (root / "locked").chmod(0o755)
        shutil.rmtree(root, ignore_errors=True)
