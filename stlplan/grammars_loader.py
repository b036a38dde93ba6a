"""Loading the LALR parsers for grammars/*.lark, shipped as ``stlplan.grammars``."""

from __future__ import annotations

from functools import cache

from lark import Lark


@cache
def parser(grammar: str, start: str) -> Lark:
    """The LALR parser for ``grammars/<grammar>.lark`` (built once per process)."""
    return Lark.open_from_package("stlplan.grammars", f"{grammar}.lark", ("",), start=start,
                                  parser="lalr", propagate_positions=True,
                                  maybe_placeholders=True)
