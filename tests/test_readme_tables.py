"""Every published figure is checkable: each README table made by `binpick report` (or `binpick leaderboard`) from
the rows shipped under docs/results/ is made again here and must equal the README's."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from binpick.experiments.cli import main

ROOT = Path(__file__).parents[1]
# the command, then its printed table; or a bold title, then a table, for each of its scenes (--table sweep)
MARKER = re.compile(r"<!-- (binpick (?:report|leaderboard) [^>]*?) -->\n"
                    r"((?:\*\*.*\n\n)?(?:\|.*\n)+(?:\n\*\*.*\n\n(?:\|.*\n)+)*)")
SHIPPED = ("attempts.jsonl.gz", "metrics.json", "rounds.jsonl.gz", "suite.json", "sweep.json", "claims.toml",
           "seeds.json")  # what a shipped folder holds


def _tables() -> list[tuple[str, str]]:
    return MARKER.findall((ROOT / "README.md").read_text())


def test_the_readme_has_report_made_tables():
    assert len(_tables()) >= 3


@pytest.mark.parametrize("command, table", _tables(), ids=[c for c, _ in _tables()])
def test_readme_table_equals_what_the_report_makes_from_the_shipped_rows(command, table, capsys, monkeypatch,
                                                                         tmp_path):
    monkeypatch.chdir(ROOT)
    args = shlex.split(command)[1:]
    if "--out" in args:  # a leaderboard writes its files: here, somewhere else
        args[args.index("--out") + 1] = str(tmp_path)
    dirs = [ROOT / a for a in args if a.startswith("docs/results/") and (ROOT / a).is_dir()]
    shipped = [d for d in dirs if any((d / name).is_file() for name in SHIPPED)]
    assert dirs and shipped == dirs, f"{command}: the rows it reads are not shipped"
    assert main(args) == 0
    printed = capsys.readouterr().out
    def rows(text: str) -> str:
        return "".join(line for line in text.splitlines(keepends=True) if line.startswith("|"))

    assert rows(printed) == rows(table)
