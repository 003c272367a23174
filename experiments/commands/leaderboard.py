"""`binpick leaderboard DIR...`: rank the proposers of suite runs (experiments.suite)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import out_path

NAME = "leaderboard"
HELP = "rank proposers of binpick suite runs of one suite: per scene and overall (Markdown, JSON, PNG)"


def add_arguments(p) -> None:
    p.add_argument("dirs", nargs="+", type=Path, help="folders made by binpick suite")
    out_path(p, "folder for leaderboard.md, leaderboard.json and leaderboard.png", required=True)


def run(args) -> int:
    from binpick.experiments.suite import leaderboard, leaderboard_markdown, leaderboard_plot, read_results
    from binpick.sim import files

    board = leaderboard(read_results(args.dirs))
    args.out.mkdir(parents=True, exist_ok=True)
    text = leaderboard_markdown(board)
    files.write_json_atomic(args.out / "leaderboard.json", board)
    files.write_text_atomic(args.out / "leaderboard.md", text)
    leaderboard_plot(board, args.out / "leaderboard.png")
    print(text)
    print(f"leaderboard in {args.out}/ (leaderboard.md, leaderboard.json, leaderboard.png)")
    return 0
