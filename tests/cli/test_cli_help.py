"""``--help`` of every command (and of keyposes itself) prints its usage and exits 0."""

from __future__ import annotations

import argparse
import re

import pytest

from keyposes.cli import build_parser, main


def _commands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


def test_every_command_is_listed():
    assert {"info", "convert", "extract", "export", "compare", "plot", "report", "batch", "demo"} <= set(_commands())


@pytest.mark.parametrize("command", [None, *_commands()])
def test_help_of_every_command(capsys, command):
    argv = ["--help"] if command is None else [command, "--help"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert out.startswith("usage: keyposes") and err == ""
    assert "%(default" not in out and "==SUPPRESS==" not in out


def test_batch_help_shows_the_real_defaults(capsys):
    # batch parses the extract options with SUPPRESS defaults (to tell given from default);
    # its help must still say each default as extract's does.
    def defaults(command: str) -> set[str]:
        assert main([command, "--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        return set(re.findall(r"\(default: ([^)]*)\)", text))

    shared = defaults("extract") - {"keyposes-out"}
    assert len(shared) >= 3
    assert shared <= defaults("batch")
