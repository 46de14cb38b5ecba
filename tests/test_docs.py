"""The documents: every link points to a file that exists, the README cites the paper and lists
every extra, matplotlib is a core dependency."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_matplotlib_is_a_core_dependency_and_the_plot_extra_an_alias():
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert any(d.startswith("matplotlib") for d in meta["dependencies"])
    assert meta["optional-dependencies"]["plot"] == []  # kept so that keyposes[plot] still installs


def _markdown_links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return [m for m in re.findall(r"\]\(([^)\s]+)\)", text) if not re.match(r"[a-z]+:", m)]


DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_every_link_in_the_docs_points_to_a_file_that_exists(doc):
    missing = [link for link in _markdown_links(doc) if not (doc.parent / link.split("#")[0]).exists()]
    assert not missing, f"{doc.name}: {missing}"
    # files named in backticks as the project's own documents must exist too
    for name in re.findall(r"`((?:docs/)?[A-Z][A-Za-z_]+\.md)`", doc.read_text()):
        assert (REPO / name).exists() or (doc.parent / name).exists(), f"{doc.name} names {name}"


def test_the_link_check_sees_a_missing_file(tmp_path):
    bad = tmp_path / "x.md"
    bad.write_text("see [the methods](METHODS.md) and [ok](x.md), `code [no](nowhere.md)`\n```\n[z](z.md)\n```\n")
    assert _markdown_links(bad) == ["METHODS.md", "x.md", "nowhere.md"]


def test_the_readme_cites_the_paper_and_says_how_tests_skip():
    text = " ".join((REPO / "README.md").read_text().split())
    assert "Motion Key-Frame Extraction by Using Optimized t-Stochastic Neighbor Embedding" in text
    assert "10.3390/sym7020395" in text and "7(2)" in text and "395" in text
    assert "pytest -rs" in text and "paper.txt" not in text  # a path users do not have
    for extra in tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]:
        assert f"`{extra}`" in text, f"extra {extra} not listed in the README"


def _layout_names() -> set[str]:
    text = (REPO / "docs" / "architecture.md").read_text()
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    table = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| layer")]
    names = re.findall(r"`(_?[a-z][a-z0-9_/]*)`", "".join(line.split("|")[2] for line in table))
    return {m.rstrip("/").rsplit("/", 1)[-1] for m in names}


def test_every_module_the_layout_table_names_exists():
    src = REPO / "src" / "keyposes"
    modules = {p.stem for p in src.rglob("*.py")} | {p.name for p in src.rglob("*") if p.is_dir()}
    code = "".join(p.read_text() for p in src.rglob("*.py"))
    modules |= {n for n in re.findall(r"^def ([a-z_]+)\(", code, re.M)}  # the functions it names beside them
    names = _layout_names()
    assert {"optimal", "channels", "_channel_kernels", "subsample", "records", "_faults"} <= names
    assert not sorted(names - modules), "docs/architecture.md names modules that do not exist"
