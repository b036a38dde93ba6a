"""Formulas: AST, parser, printer, rewrites, horizon, offline and online semantics.

The names below are imported on first use (PEP 562), so that loading one module of
the package (the parser, say) does not load the monitors and numpy with it."""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    **dict.fromkeys(("Formula", "Interval", "Var"), "stlplan.logic.ast"),
    "Dialect": "stlplan.logic.dialect",
    **dict.fromkeys(("horizon_steps", "horizon_time"), "stlplan.logic.horizon"),
    **dict.fromkeys(("Bounds", "OnlineMonitor", "monitor_trace"), "stlplan.logic.online"),
    "parse_formula": "stlplan.logic.parser",
    "to_text": "stlplan.logic.printer",
    **dict.fromkeys(("nnf", "robustify"), "stlplan.logic.rewrite"),
    **dict.fromkeys(("Policy", "Result", "Verdict", "evaluate", "robustness",
                     "robustness_signal"), "stlplan.logic.robustness"),
    "Trace": "stlplan.logic.trace",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'stlplan.logic' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
