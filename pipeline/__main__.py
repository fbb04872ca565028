"""``python -m pipeline`` is the ``groundrun`` command."""

import sys

from pipeline.cli import main

sys.exit(main())
