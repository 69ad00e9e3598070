"""cambio test suite."""
