"""Loading the LALR parsers for grammars/*.lark, shipped as ``stlplan.grammars``.

An installed wheel (or an editable install) carries the grammars as the package data of
``stlplan.grammars``; a source checkout run without installing (``python -m stlplan``
from the tree) has them in the repository's ``grammars/`` folder beside the package.
Both are looked for, in that order.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

from lark import Lark

_OPTIONS = dict(parser="lalr", propagate_positions=True, maybe_placeholders=True)
_TREE = Path(__file__).resolve().parent.parent / "grammars"


@cache
def parser(grammar: str, start: str) -> Lark:
    """The LALR parser for ``grammars/<grammar>.lark`` (built once per process)."""
    if importlib.util.find_spec("stlplan.grammars") is not None:
        return Lark.open_from_package("stlplan.grammars", f"{grammar}.lark", ("",),
                                      start=start, **_OPTIONS)
    return Lark.open(str(_TREE / f"{grammar}.lark"), start=start, **_OPTIONS)
