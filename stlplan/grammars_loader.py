"""Loading the LALR parsers for grammars/*.lark, shipped as ``stlplan.grammars``.

An installed wheel (or an editable install) carries the grammars as the package data of
``stlplan.grammars``; a source checkout run without installing (``python -m stlplan``
from the tree) has them in the repository's ``grammars/`` folder beside the package.
Both are looked for, in that order.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache
from pathlib import Path
from typing import Any

from lark import Lark

_OPTIONS: dict[str, Any] = dict(parser="lalr", propagate_positions=True,
                                maybe_placeholders=True)
_TREE = Path(__file__).resolve().parent.parent / "grammars"


def _cache_file(grammar: str, start: str) -> str | bool:
    """Where lark keeps the analysed LALR tables between runs (building them is most of
    a command's start-up): a file in the user's own cache folder (``$XDG_CACHE_HOME``
    or ``~/.cache``, made private), never a shared temporary folder, since the file is
    a pickle. Lark checks the grammar's hash (and the imported grammar files') on
    loading and rebuilds on any mismatch. False (no cache) when the folder cannot be
    made."""
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "stlplan"
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        return False
    if not os.access(root, os.W_OK):
        return False
    return str(root / f"lark-{grammar}-{start}.cache")


@cache
def parser(grammar: str, start: str) -> Lark:
    """The LALR parser for ``grammars/<grammar>.lark`` (built once per process, its
    tables cached between processes: ``_cache_file``)."""
    options = dict(_OPTIONS, cache=_cache_file(grammar, start))
    if importlib.util.find_spec("stlplan.grammars") is not None:
        return Lark.open_from_package("stlplan.grammars", f"{grammar}.lark", ("",),
                                      start=start, **options)
    return Lark.open(str(_TREE / f"{grammar}.lark"), start=start, **options)
