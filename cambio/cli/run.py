"""``cambio run TYPE``: run one node in this process against a running graph's registry."""

from __future__ import annotations

import argparse

from cambio.runtime.run import add_node_arguments, run_node


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run one node by hand", description=__doc__)
    add_node_arguments(p)
    p.set_defaults(func=run_node)
