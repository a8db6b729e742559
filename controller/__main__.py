"""`python -m pantilt.controller ...`: the `pantilt` command without its console script."""
import sys

from .cli import main

sys.exit(main())
