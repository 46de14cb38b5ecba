"""``import keyposes`` and the commands that read or print no embedding or selection load none of
the heavy libraries: numba, openTSNE, scikit-learn and matplotlib are imported on first use (each
command runs in a fresh interpreter, which then lists what it loaded)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("numba", "openTSNE", "sklearn", "matplotlib")


def loaded_after(code: str) -> list[str]:
    probe = f"import sys\n{code}\nprint(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    return [m for m in (lines[-1] if lines else "").split(",") if m]


def cli(*argv) -> str:
    return f"from keyposes.cli import main\ncode = main({[str(a) for a in argv]!r})\nassert code == 0, code\n"


def test_import_keyposes_loads_no_heavy_library():
    assert loaded_after("import keyposes") == []


@pytest.mark.parametrize(
    "argv",
    [
        ("--help",),
        ("extract", "--help"),
        ("batch", "--help"),
        ("info", "{sample}"),
        ("convert", "{sample}", "-o", "{out}"),
    ],
)
def test_light_commands_load_no_heavy_library(argv, sample_bvh, tmp_path):
    argv = [a.format(sample=sample_bvh, out=tmp_path / "c.bvh") for a in argv]
    code = (
        cli(*argv)
        if "--help" not in argv
        else ("from keyposes.cli import main\ntry:\n    main(" + repr(argv) + ")\nexcept SystemExit:\n    pass\n")
    )
    assert loaded_after(code) == []


def test_the_probe_sees_a_heavy_import():
    assert loaded_after("import keyposes.selection.optimal.channels") == ["numba"]
