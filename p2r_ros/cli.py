"""The `p2r` command line."""

import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `p2r` console script."""
    del argv
    print('p2r: not ready', file=sys.stderr)
    return 1
