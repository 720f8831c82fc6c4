from dualcrane.cli.main import main

__all__ = ["main"]
