"""A campaign's results on disk: one JSON line per finished job, appended as it arrives.

Issue 19, "Nothing lost": the lines are in ``DIR/results.jsonl``.

- Atomic rows: each row is one ``write`` of one complete line to a file opened with
  ``O_APPEND``, then ``fsync``; a process killed mid-write leaves at most a truncated
  last line, which ``read_rows`` skips (and the next append starts on a fresh line).
- Keys: a job's key is the sha256 of the canonical JSON of what determines its
  result: mission text, parameter values, command and options (seed included) and
  the stlplan version (``job_key``). A rerun of the same campaign skips every key with
  a successful row; a failed row (``"error"`` set) is retried by the next run and
  superseded by its newer row.
- Strict JSON (RFC 8259) through ``stlplan.io.strict``: infinities as "inf"/"-inf".
- One writer: a sweep holds an exclusive lock on ``DIR/.sweep.lock`` (``Store.lock``)
  while it runs, so a second sweep on the same folder is refused instead of running
  every job again beside it (duplicate rows).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from stlplan.errors import StlplanError

ROW_SCHEMA = "stlplan.campaign.row/1"
RESULTS = "results.jsonl"
LOCK = ".sweep.lock"


def job_key(job: Mapping[str, Any]) -> str:
    """Return ``sha256:<hex>`` of ``job`` together with the stlplan version.

    ``job`` is a JSON-able dict holding the mission text, parameters, command, options and
    seed; the same job under another version runs again.

    >>> job_key({"a": 1, "b": [2]}) == job_key({"b": [2], "a": 1})
    True

    Parameters
    ----------
    job : mapping of str to Any
        The job's defining fields; must be JSON-able without NaN or infinities.

    Returns
    -------
    str
        ``"sha256:"`` and 64 hex digits; independent of the order of the keys.
    """
    from stlplan import __version__
    body = json.dumps({"job": job, "stlplan": __version__}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(body.encode("utf-8")).hexdigest()


class Store:
    """The rows of one campaign folder; ``append`` is safe to call as results arrive."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / RESULTS

    def create(self) -> None:
        """Make the folder (and its parents); a file in the way is a StlplanError."""
        if self.folder.exists() and not self.folder.is_dir():
            raise StlplanError(f"--out {self.folder}: exists and is not a folder")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StlplanError(f"--out {self.folder}: cannot create the campaign folder: "
                               f"{exc.strerror or exc}") from None

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder's writer lock (``DIR/.sweep.lock``) for the ``with`` block.

        The lock (``flock``) goes with the process: a killed sweep leaves none behind.

        Returns
        -------
        context manager
            Holding the lock while the block runs.

        Raises
        ------
        StlplanError
            If another process holds it (a sweep running on the same folder).
        """
        import fcntl
        path = self.folder / LOCK
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o666)
        except OSError as exc:
            raise StlplanError(f"--out {self.folder}: cannot create its lock file {path}: "
                               f"{exc.strerror or exc}") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise StlplanError(f"--out {self.folder}: another sweep is writing to this "
                                   f"campaign folder (it holds {path}); wait for it to "
                                   f"finish, or give another --out") from None
            yield
        finally:
            os.close(fd)

    def append(self, row: Mapping[str, Any]) -> None:
        """Write ``row`` (with the row schema) as one line: one write, then fsync.

        Parameters
        ----------
        row : mapping of str to Any
            The row's fields (``key``, ``error``, results ...); infinities are written as
            ``"inf"``/``"-inf"`` strings.
        """
        from stlplan.io import strict
        line = json.dumps({"schema": ROW_SCHEMA, **strict(dict(row))}, allow_nan=False,
                          sort_keys=True, separators=(",", ":"))
        data = ("\n" if self._needs_newline() else "") + line + "\n"
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            os.write(fd, data.encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)

    def _needs_newline(self) -> bool:
        """Whether the file ends in a truncated line (a process died mid-write)."""
        try:
            with open(self.path, "rb") as fh:
                fh.seek(-1, os.SEEK_END)
                return fh.read(1) != b"\n"
        except OSError:                 # missing or empty
            return False

    def rows(self) -> Iterator[dict[str, Any]]:
        """Every complete row, oldest first (a truncated line is skipped).

        Returns
        -------
        iterator of dict
            The rows, in file order (:func:`read_rows`).

        Raises
        ------
        StlplanError
            On a row that does not match the row schema, or an unreadable file.
        """
        return read_rows(self.path)

    def latest(self) -> dict[str, dict[str, Any]]:
        """Return the newest row of each job key.

        Returns
        -------
        dict of str to dict
            The last row of each job key (a retry supersedes its failed row).

        Raises
        ------
        StlplanError
            On a row that does not match the row schema, or an unreadable file.
        """
        return {row["key"]: row for row in self.rows() if "key" in row}

    def done(self) -> set[str]:
        """Return the keys of jobs that finished without error (a rerun skips them).

        Returns
        -------
        set of str
            The keys whose newest row has no error.

        Raises
        ------
        StlplanError
            On a row that does not match the row schema, or an unreadable file.
        """
        return {key for key, row in self.latest().items() if row.get("error") is None}


def read_rows(path: str | Path) -> Iterator[dict[str, Any]]:
    """Read the rows of a results file, skipping a last line cut short by a kill.

    A line that starts a JSON object but does not end it (a write cut short by a kill) is
    skipped; any other line that is not a row (a file that is not a campaign's results)
    is a StlplanError naming ``path:line``, so nothing is appended to a file of another
    kind; a row that does not match the row schema (stlplan/schemas/campaign.row-1.json)
    is a StlplanError naming ``path:line`` and the field. A missing file has no rows.

    Parameters
    ----------
    path : str or Path
        The results file.

    Yields
    ------
    dict
        Each row, in file order.

    Raises
    ------
    StlplanError
        On a row that does not match the schema, or a line that is not a campaign row.
    """
    from stlplan.io import validate
    try:
        fh = open(path, encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return
    except OSError as exc:
        raise StlplanError(f"cannot read campaign results {path}: {exc.strerror or exc}") \
            from None
    with fh:
        for number, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                if line.startswith("{"):        # a row cut short by a kill
                    continue
                row = None
            if not (isinstance(row, dict) and row.get("schema") == ROW_SCHEMA):
                raise StlplanError(f"{path}:{number}: not a row of a campaign's results "
                                   f"(schema {ROW_SCHEMA!r}): this file is not a campaign "
                                   f"folder's results.jsonl; give the campaign another "
                                   f"--out folder")
            validate(row, ROW_SCHEMA, f"{path}:{number}")
            yield row
