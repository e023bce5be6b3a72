"""Writing output files so that a failure never leaves one that looks complete."""

import hashlib
import itertools
import json
import os
from collections.abc import Collection, Iterable, Iterator, Mapping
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


def check_outputs(inputs: Iterable[str | Path], outputs: Mapping[str, str | Path | None],
                  directories: Collection[str] = ()) -> None:
    """Refuse, before any work is spent, outputs that would destroy an input or each other.

    `outputs` maps each output's option name (for the message) to its path, None where not
    given; those named in `directories` are written as directories (a bag, a dataset, a run),
    made with any parents they lack. An output may not be an input, lie inside one or hold one
    (by resolved path, and by inode for links), name the same place as another output, be an
    existing directory where a file is written, or sit in a directory that does not exist (for a
    directory output: whose nearest existing ancestor is not a directory) or cannot be written.
    """
    given = {name: Path(path) for name, path in outputs.items() if path is not None}
    sources = [Path(source) for source in inputs]
    for name, path in given.items():
        if name not in directories and path.is_dir():
            raise ValueError(f'{name} {path} is a directory: give a file name')
        for source in sources:
            if _overlap(path, source):
                raise ValueError(f'{name} {path} would overwrite the input {source}: choose another path')
        parent = path.resolve().parent
        while name in directories and not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir() or not os.access(parent, os.W_OK):
            raise ValueError(f'cannot write {name} {path}: {parent} is not a writable directory')
    for (first, a), (second, b) in itertools.combinations(given.items(), 2):
        if _overlap(a, b):
            raise ValueError(f'{first} and {second} both name {a}: give each its own path')


def _overlap(a: Path, b: Path) -> bool:
    """Whether writing one of two paths can touch the other: the same file, or one inside the other."""
    real_a, real_b = a.resolve(), b.resolve()
    if real_a == real_b or real_a in real_b.parents or real_b in real_a.parents:
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist yet
        return False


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
