"""``groundrun settings``: print the settings in effect (defaults merged with ``--settings``)."""

from __future__ import annotations

import argparse
import json

from pipeline.settings import Settings

HELP = "print the settings in effect (defaults merged with --settings FILE) as JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ``--settings`` and ``--debug``."""


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Print the settings in effect, their source and digest, as JSON."""
    print(
        json.dumps(
            {
                "source": settings.source,
                "digest": settings.digest(),
                "settings": settings.as_dict(),
            },
            indent=2,
        )
    )
    return 0
