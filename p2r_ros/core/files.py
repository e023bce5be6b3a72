"""Writing output files so that a failure never leaves one that looks complete."""

import hashlib
import json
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


def read_versioned_json(path: Path, fmt: str, version: int) -> dict:
    """A JSON object stamped {"format": fmt, "format_version": version}, or a ValueError why not."""
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f'{path} is not valid JSON: {error}') from None
    if not isinstance(data, dict) or data.get('format') != fmt \
            or data.get('format_version') != version:
        raise ValueError(f'{path} is not a {fmt} v{version} file')
    return data


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes, read in blocks."""
    digest = hashlib.sha256()
    with Path(path).open('rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()
