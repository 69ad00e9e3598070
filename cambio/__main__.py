"""``python -m cambio``: the ``cambio`` command line. The launcher starts every node this way
(``python -m cambio run --type T ...``).

A Ctrl-C that arrives before a node has installed its own signal handlers (a graph shut down
while a node is still importing its modules) ends the process quietly with status 0 instead of
a traceback: this handler is installed before anything heavy is imported, and a node's
:meth:`~cambio.runtime.node.Node.run` replaces it with the orderly shutdown.
"""

import signal
import sys


def _interrupted_while_starting(signum: int, frame: object) -> None:
    raise SystemExit(0)


signal.signal(signal.SIGINT, _interrupted_while_starting)
from cambio.cli.main import main  # noqa: E402  (after the handler, on purpose)

sys.exit(main())
