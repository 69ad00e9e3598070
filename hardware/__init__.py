"""Motor backends behind one interface (:class:`~cambio.hardware.base.Backend`)."""

from .base import Backend, BackendHealth, HardwareError, JointReading

__all__ = ["Backend", "BackendHealth", "HardwareError", "JointReading"]
