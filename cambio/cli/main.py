"""``cambio``: one entry point, one module per verb.

Each module in :data:`COMMANDS` defines ``register(subparsers)``, which adds its verb with
``set_defaults(func=run)``; ``run(args) -> int`` is the exit status.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

COMMANDS: dict[str, tuple[str, ...]] = {
    "cambio.cli.launch": ("launch",),
    "cambio.cli.run": ("run",),
    "cambio.cli.graph": ("master", "node", "topic", "param"),
    "cambio.cli.launch_graph": ("graph",),
    "cambio.cli.snapshot": ("snapshot",),
    "cambio.cli.scenario": ("scenario",),
    "cambio.cli.experiment": ("experiment",),
    "cambio.cli.look": ("look",),
    "cambio.cli.walk": ("walk",),
    "cambio.cli.search": ("search",),
    "cambio.cli.speak": ("speak",),
    "cambio.cli.dynamixel_emulator": ("dynamixel-emulator",),
    "cambio.cli.keys": ("keys",),
    "cambio.cli.bag": ("bag",),
    "cambio.cli.foxglove": ("foxglove",),
    "cambio.cli.cameras": ("capture", "calibrate"),
}
"""Each verb module and the verbs its ``register`` adds. A command line naming a verb imports
that verb's module only: every node the launcher starts is a ``cambio run``, and importing the
launcher, the recorder and the scenario runner besides cost each process about 0.4 s of CPU."""
_GLOBAL_OPTIONS_WITH_VALUE = ("--keys", "--address")


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: with every verb, or with ``verb``'s module only."""
    parser = argparse.ArgumentParser(
        prog="cambio", description="Binocular gaze control: launch, inspect and drive a cambio "
        "node graph.")
    parser.add_argument("--keys", metavar="DIR", help="run with the CURVE keys in DIR (sets "
                        "$CAMBIO_KEYS for this process and the nodes it starts)")
    parser.add_argument("--address", metavar="IP", help="this host's address, bound and "
                        "advertised to the other nodes (sets $CAMBIO_ADDRESS; default 127.0.0.1)")
    parser.add_argument("--insecure", action="store_true", help="allow listening beyond "
                        "loopback without keys (sets $CAMBIO_INSECURE)")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name, verbs in COMMANDS.items():
        if verb is None or verb in verbs:
            importlib.import_module(name).register(sub)
    return parser


def named_verb(argv: list[str]) -> str | None:
    """The verb ``argv`` names, when it names a known one before anything else than the global
    options; None otherwise (no verb, a help request, an unknown word: the whole parser)."""
    words = iter(argv)
    for word in words:
        if word in _GLOBAL_OPTIONS_WITH_VALUE:
            next(words, None)
        elif word == "--insecure" or word.startswith(tuple(f"{o}=" for o in
                                                          _GLOBAL_OPTIONS_WITH_VALUE)):
            continue
        else:
            known = any(word in verbs for verbs in COMMANDS.values())
            return word if known else None
    return None


def main(argv: list[str] | None = None) -> int:
    if os.getcwd() not in sys.path:  # node types in the current directory, as `python -m` finds
        sys.path.append(os.getcwd())
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(named_verb(argv))
    args, extra = parser.parse_known_args(argv)
    # argparse takes the name:=value positionals in one run: those after an option land here
    if extra and hasattr(args, "assignments") and all(":=" in e for e in extra):
        args.assignments = [*args.assignments, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    for value, variable in ((args.keys, "CAMBIO_KEYS"), (args.address, "CAMBIO_ADDRESS"),
                            (args.insecure and "1", "CAMBIO_INSECURE")):
        if value:
            os.environ[variable] = value
    problem = None if args.verb == "keys" else _check_security_settings()
    if problem:
        print(f"cambio: {problem}", file=sys.stderr)
        return 2
    from cambio.runtime.transport import EndpointError

    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except EndpointError as exc:  # --master or CAMBIO_MASTER, for every verb
        print(f"cambio: {exc}", file=sys.stderr)
        return 2


def _check_security_settings() -> str | None:
    """The keys directory and address, checked once up front: a clear line, not a traceback."""
    from cambio.runtime import security

    try:
        security.keys()
        security.local_address()
    except security.SecurityError as exc:
        return str(exc)
    return None


if __name__ == "__main__":
    sys.exit(main())
