"""The ``cambio`` command line."""
