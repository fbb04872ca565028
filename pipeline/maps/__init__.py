"""Periodic-solution maps of grounded running (Andrada et al. 2013, sec. 3.2, Fig. 4).

- :mod:`pipeline.maps.search`: both fixed-point searches (:mod:`pipeline.bslip.symmetric_search`,
  :mod:`pipeline.bslip.paper_search`) over a whole chunk in one compiled loop, and what the
  maps record per point.
- :mod:`pipeline.maps.periodic`: the scan evaluator (``groundrun map``'s default).
- :mod:`pipeline.maps.summary`: the summary numbers of sec. 3.2.
- :mod:`pipeline.maps.plots`: Fig. 4A, 4C, 4D and the (k̂, φ0, GR) view.
- :mod:`pipeline.maps.slice`: a (k̂, φ0) slice at fixed GR (for the birds' overlay).
- :mod:`pipeline.maps.command`: the map options of ``groundrun map``.

See docs/maps.md. Importing this package compiles nothing.
"""
