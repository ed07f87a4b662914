"""cable_vernier: cable length measurement for large CDPR with the Vernier principle."""

__version__ = '0.1.0'
