"""The launch system: launch files as checked data (:mod:`.description`) and the machinery that
runs one as a graph of processes (:mod:`.executor`)."""

from .description import (
    Argument,
    LaunchDescription,
    LaunchError,
    NodeDescription,
    Problem,
    Respawn,
    find_launch_file,
    launch_arguments,
    load_launch,
)
from .executor import Executor

__all__ = [
    "Argument", "Executor", "LaunchDescription", "LaunchError", "NodeDescription", "Problem", "Respawn",
    "find_launch_file", "launch_arguments", "load_launch",
]
