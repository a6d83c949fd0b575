"""What several command modules share besides the option types of :mod:`parc.cli._args`: the help text of
a LIB argument and the parser of a command group (``parc library …``, ``parc models …``)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from typing import TypeAlias

    SubParsers: TypeAlias = argparse._SubParsersAction[argparse.ArgumentParser]

__all__ = ["LIB_HELP", "TRACES_HELP", "add_group"]

LIB_HELP = "a plan library: a .yaml/.yml file, a PARC-PR .txt file or an example name (see 'parc library list')"
TRACES_HELP = (
    "labelled traces: plain 'goal : a1 a2 ...' lines, the sampler's JSON lines (.jsonl) or a CSV of "
    "'sequence, goal, action' rows (.csv)"
)


def add_group(subparsers: SubParsers, name: str, *, help: str, description: str, dest: str) -> SubParsers:
    """Add the command group ``name`` and return the subparsers of its subcommands; the group without a
    subcommand prints its help and exits 2."""
    p = subparsers.add_parser(name, help=help, description=description)

    def usage(_: argparse.Namespace) -> int:
        p.print_help()
        return 2

    p.set_defaults(func=usage)
    sub: SubParsers = p.add_subparsers(dest=dest, metavar="SUBCOMMAND")
    return sub
