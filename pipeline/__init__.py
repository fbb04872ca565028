"""groundrun: grounded running in small birds, after Andrada, Rode & Blickhan (2013).

The package is organized by the data flow (see ARCHITECTURE.md)::

    ingest/ -> sync -> filter -> events -> com -> legs -> params -> criteria -> stats
    bslip/  (the dimensionless BSLIP solver)  -> scan/ (parameter maps)  -> overlay

Importing :mod:`pipeline` has no side effects; subpackages are imported on use.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
