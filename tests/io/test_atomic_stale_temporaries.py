"""A write killed with SIGKILL leaves its temporary; the next write of the same target removes it and says so.

The temporaries are made for real: a child process opens the write as keyposes does and is
killed with SIGKILL before it can move the file into place.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from keyposes.cli import main
from keyposes.io._atomic import StaleTemporaryWarning, atomic_write_text, stale_temporaries

_KILLED_MID_WRITE = """
import os, signal, sys
from keyposes.io._atomic import _open_temporary
path, fd, tmp = None, None, None
_, _, fd, tmp = _open_temporary(sys.argv[1], ())
os.write(fd, b"half a file")
print(tmp, flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def killed_mid_write(target: Path) -> Path:
    """The temporary a process killed while writing ``target`` leaves."""
    proc = subprocess.run(
        [sys.executable, "-c", _KILLED_MID_WRITE, str(target)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    tmp = Path(proc.stdout.strip())
    assert tmp.is_file() and tmp.parent == target.parent and tmp.name.startswith(f".{target.name}.")
    return tmp


def test_the_next_write_removes_the_temporary_of_a_killed_write_and_says_so(tmp_path):
    target = tmp_path / "out.txt"
    left = killed_mid_write(target)
    old_style = tmp_path / f".{target.name}.abc1_xyz.tmp"  # a name of a version before the PID was in it
    old_style.write_text("x")
    with pytest.warns(StaleTemporaryWarning, match="removed 2 temporary files") as record:
        atomic_write_text(target, "whole")
    assert len(record) == 1
    assert target.read_text() == "whole" and not left.exists() and not old_style.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_only_dead_writers_temporaries_of_that_target_are_removed(tmp_path):
    target = tmp_path / "out.txt"
    mine = tmp_path / f".out.txt.{os.getpid()}.abcdefgh.tmp"  # a live process (this one) is writing it
    other_target = killed_mid_write(tmp_path / "other.txt")
    unrelated = [tmp_path / n for n in (".out.txt.tmp", "out.txt.abcdefgh.tmp", ".out.txt.1.abcdefghi.tmp")]
    link = tmp_path / ".out.txt.abcdefgh.tmp"
    for p in [mine, *unrelated]:
        p.write_text("keep")
    link.symlink_to(tmp_path / "elsewhere")
    assert stale_temporaries(tmp_path, "out.txt") == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        atomic_write_text(target, "whole")
    assert mine.exists() and other_target.exists() and link.is_symlink() and all(p.exists() for p in unrelated)


@pytest.mark.parametrize("command", ["convert", "extract", "export", "report", "plot"])
def test_every_writing_command_cleans_its_target(tmp_path, capsys, sample_bvh, command):
    target = {
        "convert": tmp_path / "walk.bvh",
        "extract": tmp_path / "out" / "02_01_walk.keys.json",
        "export": tmp_path / "walk.glb",
        "report": tmp_path / "walk.html",
        "plot": tmp_path / "walk.png",
    }[command]
    target.parent.mkdir(exist_ok=True)
    left = killed_mid_write(target)
    fast = ["--method", "uniform", "--keys", "6"]
    argv = {
        "convert": ["convert", sample_bvh, "-o", target],
        "extract": ["extract", sample_bvh, *fast, "--out", target.parent],
        "export": ["export", sample_bvh, *fast, "-o", target],
        "report": ["report", sample_bvh, "--methods", "uniform", "--keys", "6", "-o", target],
        "plot": ["plot", sample_bvh, "--kind", "poses", *fast, "-o", target],
    }[command]
    assert main([str(a) for a in argv]) == 0
    err = capsys.readouterr().err
    assert target.is_file() and not left.exists()
    said = [line for line in err.splitlines() if "removed 1 temporary file" in line]
    assert len(said) == 1 and said[0].startswith("keyposes: warning: ") and left.name in said[0], err
