"""The decision module's libraries (thesis §4.1.4): recognition with an associative memory."""

from .memory import (
    AssociativeMemory,
    Attempt,
    MemoryFileError,
    Outcome,
    Pattern,
    activation,
)

__all__ = ["AssociativeMemory", "Attempt", "MemoryFileError", "Outcome", "Pattern", "activation"]
