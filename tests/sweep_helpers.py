"""Small helpers shared by the sweep tests: a spec file and the parsed ``sstt sweep`` line."""

from __future__ import annotations

import argparse
from pathlib import Path

from sstt_mj.cli.sweep import add_parser


def write(path: Path, text: str) -> Path:
    """``text`` written to ``path``; returns the path."""
    path.write_text(text)
    return path


def args(spec, out, *extra):
    """The parsed ``sstt sweep SPEC --out OUT --quiet ...`` arguments."""
    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["sweep", str(spec), "--out", str(out), "--quiet", *extra])
