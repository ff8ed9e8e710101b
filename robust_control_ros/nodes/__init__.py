"""One module per executable; each is a thin adapter from topics and parameters to the core."""

__all__ = []
