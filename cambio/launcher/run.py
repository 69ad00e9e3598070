"""Run one node in this process: ``python -m cambio.launcher.run --type T --name N ...``.

This is what the launcher starts for every node; ``cambio run`` is the same by hand.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys

from cambio.configuration import CONFIG_ERROR_STATUS, ConfigurationError, report_exit
from cambio.nodes import resolve_node_class
from cambio.runtime.priority import lower_priority


def configure_logging(level: str = "INFO") -> None:
    logging.basicConfig(stream=sys.stderr, level=getattr(logging, level.upper(), logging.INFO),
                        format="%(asctime)s.%(msecs)03d %(levelname)-5s %(name)s: %(message)s",
                        datefmt="%H:%M:%S")


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["a:=1", "b:=x"]`` → ``{"a": "1", "b": "x"}``; raises
    :class:`~cambio.configuration.ConfigurationError` on other forms."""
    out = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise ConfigurationError(f"expected name:=value, got {item!r}")
        out[name] = value
    return out


def _json_map(text: str, option: str) -> dict:
    """``option``'s value, a JSON object; ConfigurationError naming the option otherwise."""
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise ConfigurationError(f"{option}: not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise ConfigurationError(f"{option}: expected a JSON object, got {text!r}")
    return value


def add_node_arguments(parser: argparse.ArgumentParser, type_required: bool = True) -> None:
    parser.add_argument("--type", required=type_required,
                        help="node type (see NODE_TYPES) or module:Class")
    parser.add_argument("--name", help="node name (default: the type, or the class name "
                                       "lowercased for module:Class)")
    parser.add_argument("--namespace", default="", help="prefix of the node and its topics")
    parser.add_argument("--params", default="{}", help="parameters as a JSON map")
    parser.add_argument("--remap", default="{}", help="topic remaps as a JSON map")
    parser.add_argument("--master", help="registry endpoint (default $CAMBIO_MASTER)")
    parser.add_argument("--log-level", default="INFO")
    parser.add_argument("--nice", type=int, default=0, choices=range(20), metavar="0..19",
                        help="run the node at a CPU priority this much below the graph's")
    parser.add_argument("--batch-s", type=float, default=0.0, metavar="S",
                        help="handle what arrives at most every S seconds (0: at once)")
    parser.add_argument("assignments", nargs="*", metavar="name:=value",
                        help="parameter overrides (highest priority)")


NO_GRAPH_STATUS = 3
"""A verb's node found no graph registry within its ``--timeout`` (the CLI's "no answer")."""


def run_verb_node(verb: str, cls: type, node_type: str, params: dict, master: str | None,
                  registry_timeout_s: float = 10.0) -> int:
    """Run a node of ``cls`` in the foreground for a CLI verb (``cambio bag record``...),
    named after the verb and this process, once the graph's registry answers (within
    ``registry_timeout_s``, else one line and :data:`NO_GRAPH_STATUS`); bad parameters are one
    line and :data:`~cambio.configuration.CONFIG_ERROR_STATUS`."""
    from cambio.runtime import master_endpoint
    from cambio.runtime.client import NoGraph, registry_nodes

    configure_logging()
    try:
        node = cls(f"{node_type}_{os.getpid()}", params=params, master=master,
                   node_type=node_type)
    except ConfigurationError as exc:
        print(f"cambio {verb}: {exc}", file=sys.stderr)
        return CONFIG_ERROR_STATUS
    endpoint = master_endpoint(master)
    try:
        nodes = registry_nodes(endpoint, registry_timeout_s)
    except ConnectionError as exc:  # the graph refused this process's keys
        print(f"cambio {verb}: {exc}", file=sys.stderr)
        return 1
    if nodes is None:
        print(f"cambio {verb}: {NoGraph(endpoint, registry_timeout_s)}", file=sys.stderr)
        return NO_GRAPH_STATUS
    return node.run()


def run_node(args: argparse.Namespace) -> int:
    configure_logging(args.log_level)
    log = logging.getLogger("cambio.run")
    args.name = args.name or args.type.split(":")[-1].split(".")[-1].lower()
    if args.nice:
        lower_priority(args.nice)
    try:
        cls = resolve_node_class(args.type)
        params = {**_json_map(args.params, "--params"), **parse_assignments(args.assignments)}
        node = cls(args.name, params=params, namespace=args.namespace,
                   remap=_json_map(args.remap, "--remap"), master=args.master,
                   node_type=args.type, batch_s=args.batch_s)
    except ConfigurationError as exc:
        reason = f"cannot start node {args.name}: {exc}"
        log.error("%s", reason)
        return report_exit(reason)
    except KeyboardInterrupt:  # the graph shut down while this node was still importing
        log.info("node %s interrupted before it started", args.name)
        return 0
    return node.run()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cambio.launcher.run", description=__doc__)
    add_node_arguments(parser)
    return run_node(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
