"""The `pantilt` command line: `main` parses and dispatches; one module per command in `commands/`."""
from .app import main

__all__ = ["main"]
