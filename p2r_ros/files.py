"""Writing output files so that a failure never leaves one that looks complete."""

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling path; it replaces `path` only if the block finishes."""
    path = Path(path)
    if path.parent and not path.parent.is_dir():
        raise ValueError(f'cannot write {path}: directory {path.parent} does not exist')
    tmp = path.with_name(f'.{path.stem}.partial-{os.getpid()}{path.suffix}')
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
