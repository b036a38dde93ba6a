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
    """Lark parse tree of a mission file -> ``Stmt`` list; one method per grammar rule.

    Parameters
    ----------
    file : str
        The name shown in messages (file:line:col).
    text : str
        The mission text (for locations).
    params : mapping of str to float, optional
        The values ``$NAME`` stands for (defaults with overrides applied).
    """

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
        """Build a finite number (a SpecError at the token if it is not)."""
        return finite(tok, self._tok_loc(tok))

    def negative(self, meta, tok):
        """Build a negated finite number."""
        return -finite(tok, self._tok_loc(tok))

    def infinity(self, meta):
        """Build ``inf`` (an unbounded time)."""
        return math.inf

    def param_ref(self, meta, name):
        """Build ``$NAME``: the mission parameter's value (after overrides)."""
        if str(name) not in self.param_values:
            raise SpecError(f"no parameter {str(name)!r}; {_declared(self.param_values)}",
                            self._tok_loc(name), hint=f"declare it: param {name} = VALUE")
        return self.param_values[str(name)]

    def neg_param_ref(self, meta, name):
        """Build ``-$NAME``: the parameter's value negated."""
        return -self.param_ref(meta, name)

    def param_decl(self, meta, name, value):
        """Build a ``param NAME = VALUE`` statement with the value in force."""
        return self._stmt("param", meta, str(name), self.param_values[str(name)],
                          self._tok_loc(name))

    def word(self, meta, tok):
        """Build a bare word as a string."""
        return str(tok)

    def matrix(self, meta, *values):
        """Build a matrix literal as the tuple of its values."""
        return tuple(v for v in values if v is not None)

    def point(self, meta, *coords):
        """Build a point (x, y) as a tuple of its coordinates (m)."""
        return tuple(c for c in coords if c is not None)

    # shapes
    def box(self, meta, *v):
        """Build ``box(xmin, xmax, ymin, ymax)`` as a raw shape (kind, data, loc)."""
        return ("box", v, loc_of(meta, self.file, self.text))

    def polygon(self, meta, *pts):
        """Build ``polygon(...)`` as a raw shape (kind, points, loc)."""
        return ("polygon", pts, loc_of(meta, self.file, self.text))

    def circle(self, meta, centre, r):
        """Build ``circle(centre, r)`` as a raw shape (kind, (centre, r), loc)."""
        return ("circle", (centre, r), loc_of(meta, self.file, self.text))

    def motion(self, meta, vx, vy):
        """Build an obstacle's velocity (vx, vy) (m per time unit)."""
        return (vx, vy)

    def window(self, meta, t0, t1):
        """Build a time window (t0, t1, loc) (time units)."""
        return (t0, t1, loc_of(meta, self.file, self.text))

    def schedule(self, meta, *windows):
        """Build an obstacle's schedule: its windows."""
        return windows

    # agents
    def param(self, meta, name, value):
        """Build one model parameter (name, value, loc)."""
        return (str(name), value, self._tok_loc(name))

    def params(self, meta, *ps):
        """Build a model's parameter list."""
        return tuple(p for p in ps if p is not None)

    def assignment(self, meta, name, value):
        """Build ``NAME = VALUE`` as (name, value, loc)."""
        return (str(name), value, self._tok_loc(name))

    def lexpr(self, meta, *items):
        """Build a linear expression as [(coefficient, name, loc)], signs applied."""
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
        """Build ``c NAME`` as (coefficient, name)."""
        return (coef, name)

    def neg_name(self, meta, name):
        """Build ``-NAME`` as (-1, name)."""
        return (-1.0, name)

    def abs_bound(self, meta, expr, op, c):
        """Build a bound ``|expr| OP c``."""
        return ("abs", expr, str(op), c, loc_of(meta, self.file, self.text))

    def range_bound(self, meta, lo, op1, expr, op2, hi):
        """Build a two-sided bound ``lo OP expr OP hi``."""
        return ("range", expr, (lo, str(op1), str(op2), hi), None,
                loc_of(meta, self.file, self.text))

    def one_bound(self, meta, expr, op, c):
        """Build a one-sided bound ``expr OP c``."""
        return ("one", expr, str(op), c, loc_of(meta, self.file, self.text))

    def start_point(self, meta, point):
        """Build an agent's ``start (x, y)`` item."""
        return self._stmt("start_point", meta, point)

    def start_state(self, meta, *assignments):
        """Build an agent's ``start NAME = VALUE, ...`` item."""
        return self._stmt("start_state", meta, assignments)

    def input_bounds(self, meta, *bounds):
        """Build an agent's ``input`` bounds item."""
        return self._stmt("input", meta, bounds)

    def state_bounds(self, meta, *bounds):
        """Build an agent's ``state`` bounds item."""
        return self._stmt("state", meta, bounds)

    def size(self, meta, r):
        """Build an agent's ``size r`` item (radius, m)."""
        return self._stmt("size", meta, r)

    # objective
    def obj_term(self, meta, weight, name):
        """Build one objective term (weight, name, loc); weight 1 when omitted."""
        return (1.0 if weight is None else weight, str(name), self._tok_loc(name))

    def objective(self, meta, *items):
        """Build the objective: a sense statement, or the weighted terms with signs."""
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
        """Build the ``mission NAME`` statement."""
        return self._stmt("mission", meta, str(name))

    def dialect(self, meta, name):
        """Build the ``dialect NAME`` statement."""
        return self._stmt("dialect", meta, str(name), self._tok_loc(name))

    def time(self, meta, dt, horizon):
        """Build the ``time step DT horizon T`` statement (time units)."""
        return self._stmt("time", meta, dt, horizon)

    def workspace(self, meta, shape):
        """Build the ``workspace SHAPE`` statement."""
        return self._stmt("workspace", meta, shape)

    def region(self, meta, name, shape):
        """Build a ``region NAME = SHAPE`` statement."""
        return self._stmt("region", meta, str(name), shape, self._tok_loc(name))

    def obstacle(self, meta, name, shape, motion, schedule):
        """Build an ``obstacle`` statement with its motion and schedule."""
        return self._stmt("obstacle", meta, str(name), shape, self._tok_loc(name), motion,
                          schedule)

    def agent(self, meta, name, model, params, *items):
        """Build an ``agent NAME : MODEL(...) { ... }`` statement."""
        return self._stmt("agent", meta, str(name), str(model), params or (), items,
                          self._tok_loc(name), self._tok_loc(model))

    def label(self, meta, name):
        """Build a requirement's label (name, loc)."""
        return (str(name), self._tok_loc(name))

    def require(self, meta, label, formula):
        """Build a ``require`` statement with its formula."""
        return self._stmt("require", meta, label, formula)

    def option(self, meta, name, value):
        """Build an ``option NAME = VALUE`` statement."""
        return self._stmt("option", meta, str(name), value, self._tok_loc(name))

    # network and coordination
    def undirected_edge(self, meta, a, b):
        """Build an undirected edge ``a - b``."""
        return (str(a), str(b), False, self._tok_loc(a), self._tok_loc(b),
                loc_of(meta, self.file, self.text))

    def directed_edge(self, meta, a, b):
        """Build a directed edge ``a -> b``."""
        return (str(a), str(b), True, self._tok_loc(a), self._tok_loc(b),
                loc_of(meta, self.file, self.text))

    def edge_set(self, meta, *edges):
        """Build a set of edges."""
        return tuple(e for e in edges if e is not None)

    def timed_set(self, meta, t, edges):
        """Build an edge set in force from time ``t``."""
        return (t, edges, loc_of(meta, self.file, self.text))

    def net_edges(self, meta, *edges):
        """Build the network's fixed ``edges`` item."""
        return self._stmt("edges", meta, edges)

    def net_every(self, meta, every, *sets):
        """Build the network's ``switch every T`` item."""
        return self._stmt("switch_every", meta, every, sets)

    def net_at(self, meta, *timed):
        """Build the network's ``switch at`` item (timed edge sets)."""
        return self._stmt("switch_at", meta, timed)

    def net_dropout(self, meta, p, seed):
        """Build the network's ``dropout P [seed S]`` item."""
        return self._stmt("dropout", meta, p, None if seed is None else int(seed),
                          None if seed is None else self._tok_loc(seed))

    def net_window(self, meta, t):
        """Build the network's ``window T`` item (time units)."""
        return self._stmt("window", meta, t)

    def net_delay(self, meta, t):
        """Build the network's message ``delay T`` item."""
        return self._stmt("delay", meta, t)

    def network(self, meta, direction, *items):
        """Build the ``network directed|undirected { ... }`` statement."""
        return self._stmt("network", meta, str(direction) == "directed", items,
                          self._tok_loc(direction))

    def arrival_simultaneous(self, meta):
        """Build the ``simultaneous`` arrival rule."""
        return ("simultaneous", 0.0)

    def arrival_every(self, meta, t):
        """Build the arrival rule at intervals of ``t``."""
        return ("intervals", t)

    def leader(self, meta, name, pace):
        """Build ``leader NAME [pace R]`` as (name, loc, pace)."""
        return (str(name), self._tok_loc(name), pace)

    def coordinate(self, meta, arrival, leader):
        """Build the ``coordinate`` statement."""
        return self._stmt("coordinate", meta, arrival, leader)

    # paths and path following (their meaning is checked by mission.path_block)
    def _path(self, meta, kind, *data):
        return (kind, data, loc_of(meta, self.file, self.text))

    def path_line(self, meta, a, b):
        """Build a straight path from a to b."""
        return self._path(meta, "line", a, b)

    def path_arc(self, meta, centre, r, a0, a1):
        """Build a circular arc path (centre, radius, start and end angles)."""
        return self._path(meta, "arc", centre, r, a0, a1)

    def path_circle(self, meta, centre, r, orientation):
        """Build a full circle path with its orientation."""
        return self._path(meta, "circle", centre, r, str(orientation or "counterclockwise"))

    def path_waypoints(self, meta, *items):
        """Build a waypoint path (its points, then the optional corner ``radius``, m)."""
        return self._path(meta, "waypoints", items[:-1], items[-1])

    def path_bezier(self, meta, *points):
        """Build a Bezier path from its control points."""
        return self._path(meta, "bezier", points)

    def path_decl(self, meta, name, shape):
        """Build a ``path NAME = SHAPE`` statement."""
        return self._stmt("path", meta, str(name), shape, self._tok_loc(name))

    def follow_path(self, meta, name, speed):
        """Build an agent's ``follow PATH at SPEED`` item."""
        return self._stmt("follow", meta, str(name), speed, None, self._tok_loc(name))

    def track_path(self, meta, name, speed, s0):
        """Build an agent's ``track PATH at SPEED [from S0]`` item."""
        return self._stmt("track", meta, str(name), speed, s0, self._tok_loc(name))

    def path_offsets(self, meta, *assignments):
        """Build the path offsets of ``coordinate paths``."""
        return assignments

    def paths_leader(self, meta, name):
        """Build the ``leader NAME`` mode of path coordination."""
        return ("leader", str(name), self._tok_loc(name))

    def paths_reference(self, meta):
        """Build the ``reference`` mode of path coordination."""
        return ("reference", None, None)

    def paths_consensus(self, meta, gain):
        """Build the ``consensus GAIN`` mode of path coordination."""
        return ("consensus", gain, loc_of(meta, self.file, self.text))

    def coordinate_paths(self, meta, offsets, mode):
        """Build the ``coordinate paths`` statement."""
        return self._stmt("coordinate_paths", meta, offsets or (), mode)

    # formation (its meaning is checked by loader._Assembler._formation)
    def _names(self, names) -> tuple:
        return tuple((str(n), self._tok_loc(n)) for n in names)

    def form_agents(self, meta, *names):
        """Build a formation's ``agents`` item."""
        return self._stmt("agents", meta, self._names(names))

    def form_leaders(self, meta, *names):
        """Build a formation's ``leaders`` item."""
        return self._stmt("leaders", meta, self._names(names))

    def form_offset(self, meta, name, point):
        """Build a formation's ``offset NAME = (x, y)`` item (m)."""
        return self._stmt("offset", meta, str(name), point, self._tok_loc(name))

    def frame_arg(self, meta, name, value):
        """Build one argument of a formation frame (name, value, loc)."""
        return (str(name), value, self._tok_loc(name))

    def form_frame(self, meta, kind, *args):
        """Build a formation's ``frame KIND(...)`` item."""
        return self._stmt("frame", meta, str(kind), tuple(a for a in args if a is not None),
                          self._tok_loc(kind))

    def form_gains(self, meta, *gains):
        """Build a formation's ``gains`` item."""
        return self._stmt("gains", meta, gains)

    def form_lookahead(self, meta, d):
        """Build a formation's ``lookahead d`` item (m)."""
        return self._stmt("lookahead", meta, d)

    def formation(self, meta, shape, params, *items):
        """Build the ``formation SHAPE(...) { ... }`` statement."""
        return self._stmt("formation", meta, str(shape), params or (), items,
                          self._tok_loc(shape))

    def start(self, meta, *statements):
        """Build the whole file: its statements in order."""
        return list(statements)


def parse_mission_text(text: str, file: str,
                       overrides: Mapping[str, float] | None = None) -> list[Stmt]:
    """Parse a mission text into its statements, in order.

    Every ``$NAME`` is replaced by the value
    of ``param NAME``: its default, or ``overrides[NAME]``. ``SpecSyntaxError`` on bad
    text, ``SpecError`` for an undeclared or twice-declared parameter, and
    ``StlplanError`` for an override the mission does not declare.
    """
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
    """Return the ``param`` declarations of a parse tree, with ``overrides`` applied.

    Their defaults are plain numbers, so they are read before anything uses them.
    """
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
