"""`binpick proposers`: every proposer name binpick can reach, where it comes from and its options."""

from __future__ import annotations

NAME = "proposers"
HELP = "list every available proposer (built-in, installed plugins) with its origin and options"


def add_arguments(p) -> None:
    pass


def run(args) -> int:
    import inspect

    from binpick.detector.plugins import ENTRY_POINT_GROUP
    from binpick.detector.proposer import available, options_of
    from binpick.experiments.report import markdown_table
    from binpick.sim.errors import ConfigError

    rows = []
    for name, registered in available().items():
        try:
            options = ", ".join(k if v is inspect.Parameter.empty else f"{k}={v!r}"
                                for k, v in options_of(name).items())
        except ConfigError as e:  # an installed plugin that does not import: listed with the reason
            options = f"(unavailable: {e})"
        rows.append([name, registered.origin, registered.target, options or "-"])
    print(markdown_table(["proposer", "from", "factory", "options (--proposer-set NAME=VALUE)"], rows))
    print(f"\nAlso any plugin by path: --proposer MODULE:FACTORY; installed packages add names in the entry-point "
          f"group {ENTRY_POINT_GROUP!r} (docs/proposer-api.md).")
    return 0
