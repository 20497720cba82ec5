"""Output files: a directory appears complete or not at all; CSV from rows of dicts."""

from __future__ import annotations

import csv
import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


class OutputError(ValueError):
    """An output location that cannot be used as asked; the message is one line."""


class Interrupted(KeyboardInterrupt):
    """An interruption (Ctrl-C, SIGTERM) with a message saying what was kept."""


def write_atomically(path: Path, text: str) -> None:
    """Write ``path`` through a temporary file and a rename: never half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


@contextmanager
def atomic_dir(out: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``out``; on success it replaces ``out`` in one move,
    on any failure (or interruption) it is removed and ``out`` is left as it was."""
    if out.exists() and not force:
        raise OutputError(f"--out {str(out)!r} already exists (use --force to replace it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    # mkdtemp makes it private (0700); the result should have a normal directory's mode
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    try:
        yield tmp
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def to_csv(rows: list[dict[str, Any]]) -> str:
    """CSV with a header line from the first row's keys; None written as an empty field."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()


__all__ = ["Interrupted", "OutputError", "atomic_dir", "to_csv", "write_atomically"]
