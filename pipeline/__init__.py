"""groundrun: grounded running in small birds, after Andrada, Rode & Blickhan (2013).

The package is organized by the data flow (see ARCHITECTURE.md)::

    io/ (readers) -> trial/ (trial.json) -> physics/ (plates, x-ray, sync, filter)
      -> method/ (events, stances, com, legs, params, energy, criteria)
      -> workflow/ (load, process, batch, run, stats, overlay, figures) -> commands/, cli
    bslip/  (the dimensionless BSLIP solver)  -> scan/ (parameter maps)  -> maps/, perturb/

Importing :mod:`pipeline` has no side effects; subpackages are imported on use.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
