"""python -m reebpose: the same as the reebpose command."""

import sys

from .cli import main

sys.exit(main())
