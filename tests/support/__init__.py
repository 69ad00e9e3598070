"""Helpers shared by the tests: whole graphs in real processes, and tiny node types."""
