"""Node plumbing shared by every node: timing, diagnostics, watchdogs, parameters, bags."""

__all__ = []
