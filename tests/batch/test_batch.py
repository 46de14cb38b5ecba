"""A batch that survives anything (issue 11) and streams at database scale (issue 13).

Every promise of ``docs/batch.md`` has a test here: broken files of every kind and workers
that die are records, not crashes; the executors give identical records; ``kill -9`` of the
parent leaves no worker; Ctrl-C leaves a consistent folder; ``--resume`` skips exactly the
completed clips; other settings are refused; leftovers are cleaned.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from keyposes import Budget, Settings
from keyposes.batch import find_inputs, run_batch
from keyposes.batch._faults import FAULTS_ENV
from keyposes.batch.summary import read_ledger
from keyposes.cli import main
from keyposes.errors import SettingsError
from keyposes.result import Result

SETTINGS = Settings(method="uniform", budget=Budget(n_keys=8))
REPO = Path(__file__).resolve().parents[2]
# a worker that dies the way a native crash, os._exit or an exception would; a clip that hangs
FAULTS = {"crash.bvh": "segv", "quits.bvh": "exit", "raises.bvh": "raise", "hangs.bvh": "hang"}


def short(text: str, drop: int) -> str:
    """The BVH ``text`` without its last ``drop`` frames (a different, valid clip)."""
    head, motion = text.split("MOTION\n")
    lines = motion.splitlines()
    frames = lines[2:-drop]
    return head + "MOTION\n" + f"Frames: {len(frames)}\n" + lines[1] + "\n" + "\n".join(frames) + "\n"


@pytest.fixture
def good(tmp_path, sample_bvh):
    """Three good clips in two folders."""
    root = tmp_path / "good"
    (root / "s02").mkdir(parents=True)
    text = sample_bvh.read_text()
    (root / "s02" / "walk.bvh").write_text(text)
    (root / "s02" / "walk_short.bvh").write_text(short(text, 100))
    (root / "other.bvh").write_text(short(text, 40))
    return root


@pytest.fixture
def hostile(good, sample_bvh):
    """The good clips, plus every kind of broken file and path."""
    root = good
    text = sample_bvh.read_text()
    (root / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    (root / "junk.bvh").write_bytes(bytes(range(256)) * 20)
    (root / "empty.bvh").write_bytes(b"")
    for name in FAULTS:
        (root / name).write_text(text)  # valid clips: the fault is the worker's
    os.symlink(root / "nowhere.bvh", root / "dangling.bvh")
    (root / "folder.bvh").mkdir()
    os.mkfifo(root / "pipe.bvh")
    (root / "notes.txt").write_text("not motion")
    (root / "walk.rebuilt.bvh").write_text(text)
    return root


def ledger(out: Path) -> dict[str, dict]:
    return {Path(r["source"]).name: r for r in read_ledger(out / "records.jsonl")}


def comparable(records: dict[str, dict]) -> dict[str, dict]:
    """The records without what depends on the run (timings, where they were written)."""
    out = {}
    for name, r in records.items():
        r = {k: v for k, v in r.items() if k not in ("seconds", "output", "source")}
        if "row" in r:
            r["row"] = {k: v for k, v in r["row"].items() if k not in ("seconds", "source")}
        out[name] = r
    return out


def test_find_inputs_lists_every_path_passed_over_with_its_reason(hostile):
    found = find_inputs([hostile])
    assert {p.name for p in found.files} == {
        "walk.bvh",
        "walk_short.bvh",
        "other.bvh",
        "broken.bvh",
        "junk.bvh",
        "empty.bvh",
        *FAULTS,
    }
    reasons = {Path(s.path).name: s.reason for s in found.skipped}
    assert reasons == {
        "dangling.bvh": "a dangling symlink",
        "folder.bvh": "a directory, not a regular file",
        "pipe.bvh": "a named pipe, not a regular file",
        "notes.txt": "unsupported suffix '.txt'; batch reads .bvh, .c3d, .fbx, .amc, .npz",
        "walk.rebuilt.bvh": "a keyposes output (rebuilt clip), not an input",
    }


def test_a_batch_over_every_kind_of_broken_file_finishes_and_reports_each(hostile, tmp_path, monkeypatch):
    monkeypatch.setenv(FAULTS_ENV, json.dumps(FAULTS))
    out = tmp_path / "out"
    # 60 s: the hanging clip is stopped, and no real clip reaches it on a busy machine
    run = run_batch([hostile], SETTINGS, out, jobs=2, timeout=60)
    s = run.summary
    assert s["status"] == "complete" and not run.interrupted
    kinds = {Path(f["source"]).name: f["exit_kind"] for f in s["failed"]}
    assert kinds == {
        "broken.bvh": "format-error",
        "junk.bvh": "format-error",
        "empty.bvh": "format-error",
        "crash.bvh": "signal",
        "quits.bvh": "exit",
        "raises.bvh": "exception",
        "hangs.bvh": "timeout",
    }
    errors = {Path(f["source"]).name: f["error"] for f in s["failed"]}
    assert "SIGSEGV" in errors["crash.bvh"] and "code 3" in errors["quits.bvh"]
    assert "junk.bvh" in errors["junk.bvh"] and "injected fault" in errors["raises.bvh"]
    assert s["n_done"] == 3 and s["n_skipped"] == 5
    for rel in ("s02/walk.keys.json", "s02/walk_short.keys.json", "other.keys.json"):
        rec = json.loads((out / rel).read_text())
        assert Result.from_json(rec).settings == SETTINGS and len(rec["keys"]) == 8
    assert not list(out.rglob("crash.keys.json")), "a failed clip has no record"
    rows = ledger(out)
    assert set(rows) == {p.name for p in find_inputs([hostile]).files} | {
        Path(k.path).name for k in find_inputs([hostile]).skipped
    }
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["n_failed"] == 7
    assert (out / "summary.csv").read_text().count("\n") == 1 + 3


def test_the_cli_exits_1_and_lists_each_failure_and_skip(hostile, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(FAULTS_ENV, json.dumps({"crash.bvh": "segv", "quits.bvh": "exit"}))
    for name in ("raises.bvh", "hangs.bvh"):
        (hostile / name).unlink()
    code = main(
        [
            "batch",
            str(hostile),
            "--out",
            str(tmp_path / "out"),
            "--method",
            "uniform",
            "--keys",
            "8",
            "--jobs",
            "2",
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert code == 1
    assert "failed (signal): " in out and "worker killed by SIGSEGV" in out
    assert "failed (exit): " in out and "skipped: " + str(hostile / "pipe.bvh") in out
    assert out.startswith("complete: 3 of 8 clips done")


def test_serial_processes_and_dask_give_identical_records(hostile, tmp_path, monkeypatch):
    monkeypatch.setenv(FAULTS_ENV, json.dumps({"crash.bvh": "segv"}))
    for name in ("quits.bvh", "raises.bvh", "hangs.bvh"):
        (hostile / name).unlink()
    pytest.importorskip("dask.distributed")
    runs = {"one worker": {}, "two workers": {"jobs": 2}, "dask": {"jobs": 2, "scheduler": "local"}}
    records = {}
    for label, kw in runs.items():
        run_batch([hostile], SETTINGS, tmp_path / label.replace(" ", "_"), **kw)
        records[label] = comparable(ledger(tmp_path / label.replace(" ", "_")))
    crash = {label: r.pop("crash.bvh") for label, r in records.items()}
    assert crash["one worker"]["exit_kind"] == crash["two workers"]["exit_kind"] == "signal"
    if "dask" in crash:
        assert crash["dask"]["exit_kind"] == "worker-lost", "a worker killed under its task on Dask is data too"
    first = records["one worker"]
    assert sum(r["status"] == "ok" for r in first.values()) == 3
    for label, r in records.items():
        assert r == first, label
    in_process = comparable(
        ledger(run_batch([good_only(hostile, tmp_path)], SETTINGS, tmp_path / "serial", in_process=True).out_dir)
    )
    assert {k: v for k, v in first.items() if v["status"] == "ok"} == in_process


def good_only(root: Path, tmp_path: Path) -> Path:
    """A copy of the good clips of ``root`` (same relative names)."""
    dest = tmp_path / "good_only"
    for rel in ("s02/walk.bvh", "s02/walk_short.bvh", "other.bvh"):
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        (dest / rel).write_bytes((root / rel).read_bytes())
    return dest


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (Linux /proc)."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(d.name)] = int(fields[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parents.items() if pp == p}
        out |= kids
        todo.extend(kids)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _batch_process(args, faults, tmp_path) -> subprocess.Popen:
    env = {**os.environ, FAULTS_ENV: json.dumps(faults), "PYTHONPATH": str(REPO / "src")}
    return subprocess.Popen(
        [sys.executable, "-m", "keyposes", "batch", *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(condition, seconds: float = 120) -> None:
    end = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > end:
            raise AssertionError("timed out waiting")
        time.sleep(0.1)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_the_parent_leaves_no_worker(good, tmp_path):
    proc = _batch_process(
        [good, "--out", tmp_path / "out", "--method", "uniform", "--jobs", "2"],
        {"walk.bvh": "hang", "walk_short.bvh": "hang", "other.bvh": "hang"},
        tmp_path,
    )
    try:
        _wait_for(lambda: len(_children(proc.pid)) >= 2)
        workers = _children(proc.pid)
        time.sleep(1.0)  # let them take their tasks
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        _wait_for(lambda: not any(_alive(w) for w in workers), 30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def test_ctrl_c_stops_promptly_and_leaves_a_consistent_folder(good, tmp_path):
    for i in range(5):
        (good / f"more{i}.bvh").write_bytes((good / "other.bvh").read_bytes())
    faults = {f"more{i}.bvh": "sleep:3" for i in range(5)}
    out = tmp_path / "out"
    args = [good, "--out", out, "--method", "uniform", "--keys", "8", "--jobs", "1"]
    proc = _batch_process(args, faults, tmp_path)
    try:
        # the clips run in name order: more0 (3 s) first, then more1 ...; stop during more1
        _wait_for(lambda: (out / "records.jsonl").exists() and sum(1 for _ in read_ledger(out / "records.jsonl")))
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    manifest = json.loads((out / "manifest.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert manifest["status"] == summary["status"] == "interrupted"
    assert summary["n_not_started"] >= 1, "queued clips are not started"
    assert summary["n_done"] + summary["n_failed"] + summary["n_not_started"] == 8
    assert not list(out.rglob("*.tmp"))
    for rec in out.rglob("*.keys.json"):
        json.loads(rec.read_text())  # every record there is whole
    # and --resume finishes the run
    assert (
        main(["batch", str(good), "--out", str(out), "--method", "uniform", "--keys", "8", "--resume", "--quiet"]) == 0
    )
    again = json.loads((out / "summary.json").read_text())
    assert again["status"] == "complete" and again["n_done"] == 8 and again["n_resumed"] == summary["n_done"]


def test_resume_skips_exactly_the_completed_clips_and_redoes_a_changed_one(good, tmp_path, sample_bvh):
    out = tmp_path / "out"
    run_batch([good], SETTINGS, out)
    (good / "other.bvh").write_text(short(sample_bvh.read_text(), 60))  # changed input
    (out / "s02" / "walk_short.keys.json").unlink()  # an output lost
    s = run_batch([good], SETTINGS, out, resume=True).summary
    rows = ledger(out)
    assert {n for n, r in rows.items() if r["status"] == "resumed"} == {"walk.bvh"}
    assert {n for n, r in rows.items() if r["status"] == "ok"} == {"other.bvh", "walk_short.bvh"}
    assert s["n_done"] == 3 and s["n_resumed"] == 1
    assert json.loads((out / "other.keys.json").read_text())["n_frames"] == 344 - 60
    assert any(k["reason"].startswith("resumed") for k in s["skipped"])


def test_a_record_of_an_older_input_does_not_outlive_its_failure(good, tmp_path):
    out = tmp_path / "out"
    run_batch([good], SETTINGS, out)
    (good / "other.bvh").write_text("HIERARCHY\n")
    run_batch([good], SETTINGS, out, resume=True)
    assert not (out / "other.keys.json").exists()
    assert ledger(out)["other.bvh"]["exit_kind"] == "format-error"


def test_a_run_with_other_settings_is_refused_never_mixed(good, tmp_path, capsys):
    out = tmp_path / "out"
    run_batch([good], SETTINGS, out)
    with pytest.raises(SettingsError, match="other settings"):
        run_batch([good], SETTINGS.replace(method="greedy"), out)
    code = main(["batch", str(good), "--out", str(out), "--method", "greedy", "--keys", "8", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--out" in err and "--overwrite" in err and "method" in err
    assert json.loads((out / "manifest.json").read_text())["settings"]["method"] == "uniform", "nothing touched"
    run_batch([good], SETTINGS.replace(method="greedy"), out, overwrite=True)
    assert {json.loads(p.read_text())["method"] for p in out.rglob("*.keys.json")} == {"greedy"}


def test_outputs_without_a_manifest_are_refused(good, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    with pytest.raises(SettingsError, match="without a manifest"):
        run_batch([good], SETTINGS, out)


def test_leftover_temporary_files_are_cleaned(good, tmp_path):
    out = tmp_path / "out"
    (out / "s02").mkdir(parents=True)
    left = [out / ".summary.json.k3j_x9a2.tmp", out / "s02" / ".walk.keys.json.abcd1234.tmp"]
    for p in left:
        p.write_text("half")
    keep = out / "s02" / "mine.tmp"
    keep.write_text("not ours")
    s = run_batch([good], SETTINGS, out).summary
    assert not any(p.exists() for p in left) and keep.exists()
    assert sorted(s["cleaned_temporary_files"]) == sorted(map(str, left))


def test_settings_from_a_config_file_and_a_manifest_repeat_a_run(good, tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text('method = "uniform"\n[budget]\nn_keys = 8\n[reading]\nlength_unit = "cmu"\n')
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert main(["batch", str(good), "--out", str(a), "--config", str(cfg), "--quiet"]) == 0
    manifest = json.loads((a / "manifest.json").read_text())
    assert manifest["settings"] == SETTINGS.to_dict() and manifest["reading"]["length_unit"] == "cmu"
    assert main(["batch", str(good), "--out", str(b), "--config", str(a / "manifest.json"), "--quiet"]) == 0
    assert comparable(ledger(a)) == comparable(ledger(b))
    # an option given on the command line overrides the file's
    assert main(["batch", str(good), "--out", str(c), "--config", str(cfg), "--rate", "0.05", "--quiet"]) == 0
    budget = json.loads((c / "manifest.json").read_text())["settings"]["budget"]
    assert budget["n_keys"] is None and budget["key_rate"] == 0.05
    cfg.write_text('method = "uniform"\nspeed = 3\n')
    assert main(["batch", str(good), "--out", str(tmp_path / "d"), "--config", str(cfg)]) == 2
    assert "unknown setting(s) speed" in capsys.readouterr().err


def test_progress_bar_only_when_asked_or_on_a_terminal(good, tmp_path, capsys):
    assert main(["batch", str(good), "--out", str(tmp_path / "a"), "--method", "uniform", "--keys", "8"]) == 0
    assert "3/3" not in capsys.readouterr().err  # stderr is not a terminal here
    assert (
        main(["batch", str(good), "--out", str(tmp_path / "b"), "--method", "uniform", "--keys", "8", "--progress"])
        == 0
    )
    err = capsys.readouterr().err
    assert "3/3" in err and "clip/s" in err and "done=3" in err


def test_summary_is_worst_clip_first_with_percentiles_over_clips(good, tmp_path):
    s = run_batch([good], SETTINGS, tmp_path / "out").summary
    worst = [r["position_max_cm"] for r in s["worst_clips"]]
    assert worst == sorted(worst, reverse=True) and len(worst) == 3
    assert s["position_max_cm_percentiles"]["100"] == worst[0] == s["worst"]["position_max_cm"]
    assert s["worst"]["source"] == s["worst_clips"][0]["source"] and "position_max_frame" in s["worst"]
    assert s["n_keys"] == 24 and s["n_frames"] == 343 + 243 + 303


def test_clips_sharing_a_stem_keep_apart(tmp_path, sample_bvh):
    src = tmp_path / "db"
    src.mkdir()
    (src / "walk.bvh").write_bytes(sample_bvh.read_bytes())
    (src / "walk.BVH").write_bytes(sample_bvh.read_bytes())
    run_batch([src], SETTINGS, tmp_path / "out")
    # names are compared case-folded (on a disk that ignores case the two would be one file)
    assert sorted(p.name for p in (tmp_path / "out").glob("*.keys.json")) == [
        "walk.BVH.keys.json",
        "walk.bvh~2.keys.json",
    ]


def test_batch_runs_each_clips_tsne_on_one_thread_unless_told():
    from keyposes.batch import one_thread_per_clip
    from keyposes.settings import Settings

    assert one_thread_per_clip(Settings()).embedding_options["n_jobs"] == 1
    told = Settings(embedding_options={"n_jobs": 2})
    assert one_thread_per_clip(told) is told
    assert one_thread_per_clip(Settings(method="uniform")) == Settings(method="uniform")
