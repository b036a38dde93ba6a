"""Parsing mission files (grammars/mission.lark) into a list of statements.

The formula inside each ``require`` is built by the same ``FormulaBuilder`` as on
the command line (merged in under the grammar's ``formula`` namespace). Meaning
(names, geometry, times) is checked afterwards by ``loader.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lark import Token, Transformer, v_args
from lark.visitors import merge_transformers

from stlplan.grammars_loader import parser
from stlplan.logic.parser import FormulaBuilder, finite, transform
from stlplan.source import Loc, loc_of
from stlplan.syntax import parse_or_raise

MISSION_MISTAKES: dict[str, list[str]] = {
    "a region is written `region NAME = box(xmin, xmax, ymin, ymax)`":
        ["region A box(0, 1, 0, 1)", "region = box(0, 1, 0, 1)"],
    "`time` takes `step DT horizon T`": ["time 0.5 20", "time step 0.5"],
    "a box takes four numbers: box(xmin, xmax, ymin, ymax)":
        ["workspace box(0, 1, 0)", "region A = box(0, 1)"],
    "an agent is written `agent NAME : MODEL(...) { ... }`": ["agent q quadrotor_hover {}"],
}


@dataclass(frozen=True)
class Stmt:
    """One statement: its keyword, its parts, and where it stands."""

    kind: str
    args: tuple
    loc: Loc | None = field(default=None, compare=False)


@v_args(meta=True, inline=True)
class MissionBuilder(Transformer):
    def __init__(self, file: str, text: str):
        super().__init__()
        self.file, self.text = file, text

    def _stmt(self, kind: str, meta, *args) -> Stmt:
        return Stmt(kind, args, loc_of(meta, self.file, self.text))

    def _tok_loc(self, tok: Token) -> Loc | None:
        return loc_of(tok, self.file, self.text)

    # numbers and values
    def snum(self, meta, tok):
        return finite(tok, self._tok_loc(tok))

    def negative(self, meta, tok):
        return -finite(tok, self._tok_loc(tok))

    def infinity(self, meta):
        return math.inf

    def word(self, meta, tok):
        return str(tok)

    def matrix(self, meta, *values):
        return tuple(v for v in values if v is not None)

    def point(self, meta, *coords):
        return tuple(c for c in coords if c is not None)

    # shapes
    def box(self, meta, *v):
        return ("box", v, loc_of(meta, self.file, self.text))

    def polygon(self, meta, *pts):
        return ("polygon", pts, loc_of(meta, self.file, self.text))

    def circle(self, meta, centre, r):
        return ("circle", (centre, r), loc_of(meta, self.file, self.text))

    def motion(self, meta, vx, vy):
        return (vx, vy)

    def window(self, meta, t0, t1):
        return (t0, t1, loc_of(meta, self.file, self.text))

    def schedule(self, meta, *windows):
        return windows

    # agents
    def param(self, meta, name, value):
        return (str(name), value, self._tok_loc(name))

    def params(self, meta, *ps):
        return tuple(p for p in ps if p is not None)

    def assignment(self, meta, name, value):
        return (str(name), value, self._tok_loc(name))

    def lexpr(self, meta, *items):
        terms, sign = [], 1.0
        for item in items:
            if isinstance(item, Token) and item.type.endswith("ADDSUB"):
                sign = -1.0 if item == "-" else 1.0
                continue
            coef, name = (1.0, item) if isinstance(item, Token) else item
            terms.append((sign * coef, str(name), self._tok_loc(name)))
            sign = 1.0
        return terms

    def scaled_name(self, meta, coef, name):
        return (coef, name)

    def neg_name(self, meta, name):
        return (-1.0, name)

    def abs_bound(self, meta, expr, op, c):
        return ("abs", expr, str(op), c, loc_of(meta, self.file, self.text))

    def range_bound(self, meta, lo, op1, expr, op2, hi):
        return ("range", expr, (lo, str(op1), str(op2), hi), None,
                loc_of(meta, self.file, self.text))

    def one_bound(self, meta, expr, op, c):
        return ("one", expr, str(op), c, loc_of(meta, self.file, self.text))

    def start_point(self, meta, point):
        return self._stmt("start_point", meta, point)

    def start_state(self, meta, *assignments):
        return self._stmt("start_state", meta, assignments)

    def input_bounds(self, meta, *bounds):
        return self._stmt("input", meta, bounds)

    def state_bounds(self, meta, *bounds):
        return self._stmt("state", meta, bounds)

    def size(self, meta, r):
        return self._stmt("size", meta, r)

    # objective
    def obj_term(self, meta, weight, name):
        return (1.0 if weight is None else weight, str(name), self._tok_loc(name))

    def objective(self, meta, *items):
        if len(items) == 2 and isinstance(items[0], Token) and items[0].type.endswith("SENSE"):
            return self._stmt("objective", meta, str(items[0]), items[1])
        terms, sign = [], 1.0
        for item in items:
            if isinstance(item, Token):
                sign = -1.0 if item == "-" else 1.0
                continue
            w, name, loc = item
            terms.append((sign * w, name, loc))
            sign = 1.0
        return terms

    # statements
    def mission_name(self, meta, name):
        return self._stmt("mission", meta, str(name))

    def dialect(self, meta, name):
        return self._stmt("dialect", meta, str(name), self._tok_loc(name))

    def time(self, meta, dt, horizon):
        return self._stmt("time", meta, dt, horizon)

    def workspace(self, meta, shape):
        return self._stmt("workspace", meta, shape)

    def region(self, meta, name, shape):
        return self._stmt("region", meta, str(name), shape, self._tok_loc(name))

    def obstacle(self, meta, name, shape, motion, schedule):
        return self._stmt("obstacle", meta, str(name), shape, self._tok_loc(name), motion,
                          schedule)

    def agent(self, meta, name, model, params, *items):
        return self._stmt("agent", meta, str(name), str(model), params or (), items,
                          self._tok_loc(name), self._tok_loc(model))

    def label(self, meta, name):
        return (str(name), self._tok_loc(name))

    def require(self, meta, label, formula):
        return self._stmt("require", meta, label, formula)

    def option(self, meta, name, value):
        return self._stmt("option", meta, str(name), value, self._tok_loc(name))

    # network and coordination
    def undirected_edge(self, meta, a, b):
        return (str(a), str(b), False, self._tok_loc(a), self._tok_loc(b),
                loc_of(meta, self.file, self.text))

    def directed_edge(self, meta, a, b):
        return (str(a), str(b), True, self._tok_loc(a), self._tok_loc(b),
                loc_of(meta, self.file, self.text))

    def edge_set(self, meta, *edges):
        return tuple(e for e in edges if e is not None)

    def timed_set(self, meta, t, edges):
        return (t, edges, loc_of(meta, self.file, self.text))

    def net_edges(self, meta, *edges):
        return self._stmt("edges", meta, edges)

    def net_every(self, meta, every, *sets):
        return self._stmt("switch_every", meta, every, sets)

    def net_at(self, meta, *timed):
        return self._stmt("switch_at", meta, timed)

    def net_dropout(self, meta, p, seed):
        return self._stmt("dropout", meta, p, None if seed is None else int(seed),
                          None if seed is None else self._tok_loc(seed))

    def net_window(self, meta, t):
        return self._stmt("window", meta, t)

    def network(self, meta, direction, *items):
        return self._stmt("network", meta, str(direction) == "directed", items,
                          self._tok_loc(direction))

    def arrival_simultaneous(self, meta):
        return ("simultaneous", 0.0)

    def arrival_every(self, meta, t):
        return ("intervals", t)

    def leader(self, meta, name, pace):
        return (str(name), self._tok_loc(name), pace)

    def coordinate(self, meta, arrival, leader):
        return self._stmt("coordinate", meta, arrival, leader)

    def start(self, meta, *statements):
        return list(statements)


def parse_mission_text(text: str, file: str) -> list[Stmt]:
    """The statements of a mission file, in order; ``SpecSyntaxError`` on bad text."""
    tree = parse_or_raise(parser("mission", "start"), text, file, MISSION_MISTAKES)
    builder = merge_transformers(MissionBuilder(file, text), formula=FormulaBuilder(file, text))
    return transform(builder, tree)
