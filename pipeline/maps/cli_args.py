"""The map-specific options of ``groundrun map`` (argparse only: nothing heavy is imported).

:func:`add_map_arguments` runs whenever ``groundrun``'s parser is built (``groundrun --help``
included), so this module imports only the standard library; what the options do is in
:mod:`pipeline.maps.command`.
"""

from __future__ import annotations

import argparse

_MAP_OPTIONS = ("search", "summary_json", "plots", "curves", "attack_out", "attack_map")


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--search``, ``--summary-json``, ``--plots``, ``--curves``, ``--attack-out`` and ``--attack-map``."""
    group = parser.add_argument_group("periodic-solution map (evaluator 'periodic')")
    group.add_argument(
        "--search",
        choices=("paper", "exhaustive", "both", "auto"),
        default=None,
        help="fixed-point search: the paper's ten starts, the exhaustive symmetric search, both, "
        "or auto (both up to [maps] auto_both_max_points grid points, exhaustive above; "
        "default: settings [maps] search)",
    )
    group.add_argument(
        "--summary-json", metavar="FILE", default=None, help="also save the printed summary as JSON"
    )
    group.add_argument(
        "--plots", metavar="DIR", default=None, help="write Fig. 4A/4C/4D as PNG and SVG into DIR"
    )
    group.add_argument(
        "--curves",
        metavar="FILE",
        default=None,
        help="traced boundary curves (`groundrun boundary`'s *_curves.csv) drawn on the --plots figures",
    )
    group.add_argument(
        "--attack-out",
        metavar="FILE.nc",
        default=None,
        help="after a fixed-aperture map, also scan the fixed-angle-of-attack map over the same "
        "k_hat and E_hat axes with an alpha0 range covering every touch-down angle of its solutions",
    )
    group.add_argument(
        "--attack-map",
        metavar="FILE.nc",
        default=None,
        help="an existing fixed-angle-of-attack map for the summary (volume ratio) and Fig. 4D",
    )


def wants_maps(args: argparse.Namespace) -> bool:
    """Whether any of the map-specific options was given."""
    return any(getattr(args, name, None) is not None for name in _MAP_OPTIONS)
