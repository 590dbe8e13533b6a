"""``python -m jaxdipole.cli``: the ``jaxdipole`` command."""

import sys

from jaxdipole.cli import main

sys.exit(main())
