"""Formulas: AST, parser, printer, rewrites, horizon, offline and online semantics."""

from stlplan.logic.ast import Formula, Interval, Var
from stlplan.logic.dialect import Dialect
from stlplan.logic.horizon import horizon_steps, horizon_time
from stlplan.logic.online import Bounds, OnlineMonitor, monitor_trace
from stlplan.logic.parser import parse_formula
from stlplan.logic.printer import to_text
from stlplan.logic.rewrite import nnf, robustify
from stlplan.logic.robustness import (Policy, Result, Verdict, evaluate, robustness,
                                      robustness_signal)
from stlplan.logic.trace import Trace

__all__ = ["Bounds", "Dialect", "Formula", "Interval", "OnlineMonitor", "Policy", "Result",
           "Trace", "Var", "Verdict", "monitor_trace",
           "evaluate", "horizon_steps", "horizon_time", "nnf", "parse_formula", "robustify",
           "robustness", "robustness_signal", "to_text"]
