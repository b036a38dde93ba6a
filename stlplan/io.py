"""Writing output files atomically, never over an input."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from stlplan.errors import StlplanError


def write_atomic(path: str | Path, data: str | bytes, inputs: tuple[str | Path, ...] = ()) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename,
    so a reader never sees half a file. Refuses to write over any of ``inputs``."""
    path = Path(path)
    for src in inputs:
        if Path(src).exists() and path.exists() and os.path.samefile(src, path):
            raise StlplanError(f"refusing to overwrite the input file {src}")
    if path.exists() and not path.resolve().is_file():
        # a device or pipe (/dev/stdout, a FIFO): nothing to replace, write straight to it
        with open(path, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
        return
    path = path.resolve() if path.is_symlink() else path   # replace the target, keep the link
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise StlplanError(f"cannot write {path}: no such folder {folder}")
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
