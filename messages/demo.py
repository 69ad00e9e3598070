"""Messages of the demo graph (``launch/demo.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import Header, Message, array_field, register


@register
@dataclass(kw_only=True)
class Count(Message):
    """A counter value and a free text."""

    SCHEMA = "cambio/Count"
    header: Header = field(default_factory=Header)
    value: int
    text: str = ""


@register
@dataclass(kw_only=True)
class Array(Message):
    """Any numpy array (shape and dtype travel with it)."""

    SCHEMA = "cambio/Array"
    header: Header = field(default_factory=Header)
    data: np.ndarray = array_field(None)
