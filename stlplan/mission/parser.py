"""Parsing mission files (grammars/mission.lark) into a list of statements.

The formula inside each ``require`` is built by the same ``FormulaBuilder`` as on
the command line (merged in under the grammar's ``formula`` namespace). Meaning
(names, geometry, times) is checked afterwards by ``loader.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from collections.abc import Mapping

from lark import Token, Transformer, Tree, v_args
from lark.visitors import merge_transformers

from stlplan.grammars_loader import parser
from stlplan.logic.parser import FormulaBuilder, finite, transform
from stlplan.errors import SpecError, StlplanError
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
    def __init__(self, file: str, text: str, params: Mapping[str, float] | None = None):
        super().__init__()
        self.file, self.text = file, text
        self.param_values = dict(params or {})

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

    def param_ref(self, meta, name):
        if str(name) not in self.param_values:
            raise SpecError(f"no parameter {str(name)!r}; {_declared(self.param_values)}",
                            self._tok_loc(name), hint=f"declare it: param {name} = VALUE")
        return self.param_values[str(name)]

    def neg_param_ref(self, meta, name):
        return -self.param_ref(meta, name)

    def param_decl(self, meta, name, value):
        return self._stmt("param", meta, str(name), self.param_values[str(name)],
                          self._tok_loc(name))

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

    def net_delay(self, meta, t):
        return self._stmt("delay", meta, t)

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

    # paths and path following (their meaning is checked by mission.path_block)
    def _path(self, meta, kind, *data):
        return (kind, data, loc_of(meta, self.file, self.text))

    def path_line(self, meta, a, b):
        return self._path(meta, "line", a, b)

    def path_arc(self, meta, centre, r, a0, a1):
        return self._path(meta, "arc", centre, r, a0, a1)

    def path_circle(self, meta, centre, r, orientation):
        return self._path(meta, "circle", centre, r, str(orientation or "counterclockwise"))

    def path_waypoints(self, meta, *items):
        return self._path(meta, "waypoints", items[:-1], items[-1])

    def path_bezier(self, meta, *points):
        return self._path(meta, "bezier", points)

    def path_decl(self, meta, name, shape):
        return self._stmt("path", meta, str(name), shape, self._tok_loc(name))

    def follow_path(self, meta, name, speed):
        return self._stmt("follow", meta, str(name), speed, None, self._tok_loc(name))

    def track_path(self, meta, name, speed, s0):
        return self._stmt("track", meta, str(name), speed, s0, self._tok_loc(name))

    def path_offsets(self, meta, *assignments):
        return assignments

    def paths_leader(self, meta, name):
        return ("leader", str(name), self._tok_loc(name))

    def paths_reference(self, meta):
        return ("reference", None, None)

    def paths_consensus(self, meta, gain):
        return ("consensus", gain, loc_of(meta, self.file, self.text))

    def coordinate_paths(self, meta, offsets, mode):
        return self._stmt("coordinate_paths", meta, offsets or (), mode)

    # formation (its meaning is checked by loader._Assembler._formation)
    def _names(self, names) -> tuple:
        return tuple((str(n), self._tok_loc(n)) for n in names)

    def form_agents(self, meta, *names):
        return self._stmt("agents", meta, self._names(names))

    def form_leaders(self, meta, *names):
        return self._stmt("leaders", meta, self._names(names))

    def form_offset(self, meta, name, point):
        return self._stmt("offset", meta, str(name), point, self._tok_loc(name))

    def frame_arg(self, meta, name, value):
        return (str(name), value, self._tok_loc(name))

    def form_frame(self, meta, kind, *args):
        return self._stmt("frame", meta, str(kind), tuple(a for a in args if a is not None),
                          self._tok_loc(kind))

    def form_gains(self, meta, *gains):
        return self._stmt("gains", meta, gains)

    def form_lookahead(self, meta, d):
        return self._stmt("lookahead", meta, d)

    def formation(self, meta, shape, params, *items):
        return self._stmt("formation", meta, str(shape), params or (), items,
                          self._tok_loc(shape))

    def start(self, meta, *statements):
        return list(statements)


def parse_mission_text(text: str, file: str,
                       overrides: Mapping[str, float] | None = None) -> list[Stmt]:
    """The statements of a mission file, in order, every ``$NAME`` replaced by the value
    of ``param NAME``: its default, or ``overrides[NAME]``. ``SpecSyntaxError`` on bad
    text, ``SpecError`` for an undeclared or twice-declared parameter, and
    ``StlplanError`` for an override the mission does not declare."""
    tree = parse_or_raise(parser("mission", "start"), text, file, MISSION_MISTAKES)
    params = _param_values(tree, file, text, overrides or {})
    builder = merge_transformers(MissionBuilder(file, text, params),
                                 formula=FormulaBuilder(file, text, params))
    return transform(builder, tree)


def _declared(params: Mapping[str, float]) -> str:
    return ("the mission declares: " + ", ".join(sorted(params))) if params else \
        "the mission declares no parameters (param NAME = VALUE)"


def _param_values(tree: Tree, file: str, text: str,
                  overrides: Mapping[str, float]) -> dict[str, float]:
    """The ``param`` declarations of a parse tree (their defaults are plain numbers, so
    they are read before anything uses them), with ``overrides`` applied."""
    out: dict[str, float] = {}
    lines: dict[str, int | None] = {}
    for node in tree.children:
        if not (isinstance(node, Tree) and node.data == "param_decl"):
            continue
        name, default = node.children
        loc = loc_of(name, file, text)
        if str(name) in out:
            raise SpecError(f"parameter {str(name)!r} is declared twice (first at line "
                            f"{lines[str(name)]})", loc)
        kind = default.data
        if kind in ("param_ref", "neg_param_ref"):
            raise SpecError(f"the default of parameter {str(name)!r} must be a number, not "
                            "another parameter", loc)
        value = math.inf if kind == "infinity" else finite(default.children[0], loc)
        out[str(name)], lines[str(name)] = (-value if kind == "negative" else value), \
            (loc.line if loc else None)
    for name, value in overrides.items():
        if name not in out:
            raise StlplanError(f"{file}: cannot set parameter {name!r}: {_declared(out)}")
        if not math.isfinite(float(value)):
            raise StlplanError(f"parameter {name}={value}: expected a finite number")
        out[name] = float(value)
    return out
