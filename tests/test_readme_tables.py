"""Every published figure is checkable: each README table made by `binpick report` from the rows shipped
under docs/results/ is made again here and must equal the README's."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from binpick.experiments.cli import main

ROOT = Path(__file__).parents[1]
MARKER = re.compile(r"<!-- (binpick report [^>]*?) -->\n((?:\|.*\n)+)")


def _tables() -> list[tuple[str, str]]:
    return MARKER.findall((ROOT / "README.md").read_text())


def test_the_readme_has_report_made_tables():
    assert len(_tables()) >= 3


@pytest.mark.parametrize("command, table", _tables(), ids=[c for c, _ in _tables()])
def test_readme_table_equals_what_the_report_makes_from_the_shipped_rows(command, table, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    args = shlex.split(command)[1:]
    dirs = [ROOT / a for a in args if a.startswith("docs/results/") and (ROOT / a).is_dir()]
    shipped = [d for d in dirs if (d / "attempts.jsonl.gz").is_file() or (d / "metrics.json").is_file()]
    assert dirs and shipped == dirs, f"{command}: the rows it reads are not shipped"
    assert main(args) == 0
    assert capsys.readouterr().out == table
