"""Loading a mission file: parse, check every name, shape and time, resolve the formula.

The formula is resolved against the mission (agents made explicit, region names
turned into ``in(agent, region)``). Each failure is a ``SpecError`` at file:line:col.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from collections.abc import Mapping
from pathlib import Path

from shapely.geometry import Point
from shapely.validation import explain_validity

from stlplan.backends import PLANNERS
from stlplan.milp.registry import SOLVERS
from stlplan.dynamics.models import resolve_model
from stlplan.errors import SpecError
from stlplan.logic import ast
from stlplan.logic.dialect import Dialect, check_dialect
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.parser import KEYWORDS
from stlplan.logic.printer import number
from stlplan.mission.formation_block import SIGNALS as FORMATION_SIGNALS
from stlplan.mission.formation_block import load_formation
from stlplan.mission.path_block import check_signals, load_following, path_signals
from stlplan.mission.geometry import Region, Shape
from stlplan.mission.model import (MAGNITUDE, OBJECTIVE_TERMS, Agent, Bound, Coordination,
                                   Mission, Network, Objective, Requirement)
from stlplan.mission.parser import Stmt, parse_mission_text
from stlplan.source import Loc

MISSION_SUFFIX = ".stl"
#: each option's allowed values, or ``float``: a positive number
OPTIONS: dict[str, type | tuple]
OPTIONS = {"backend": tuple(PLANNERS), "solver": tuple(SOLVERS), "cell": float,
           "time_limit": float, "neighbours": (4.0, 8.0), "margin": float,
           "intersample": ("on", "off"), "effort": ("l1", "quadratic"),
           # log-obstacles is written log_obstacles: a `-` is no part of an option value
           "disjunctions": ("binary", "log", "log_obstacles", "flow"), "tube": float,
           "avoidance": ("auto", "eager", "lazy"),
           # seconds for the whole diagnosis of an infeasible MILP (planner.diagnose)
           "diagnosis_time": float,
           # stop: every agent ends at rest (stlplan.milp.planner.terminal_stop)
           "terminal": ("free", "stop"),
           # the largest MILP built, in nonzeros (stlplan.milp.planner.check_size)
           "max_model_size": float,
           # maximize robustness: ask first for rho at its bound (stlplan/milp/attain.py)
           "bound_first": ("on", "off")}
#: how far outside the workspace a region or a start may lie and still count as inside (m)
_ROOM = 1e-9
_SINGLE = ("mission", "dialect", "time", "workspace", "objective", "network", "coordinate",
           "coordinate_paths",
           "formation")


def load_mission(path: str | Path, overrides: Mapping[str, float] | None = None) -> Mission:
    """Read and validate a mission file (``*.stl``).

    The grammar is grammars/mission.lark; the semantics (times in time units, lengths
    in metres) are those of docs/design.md "Conventions that every part relies on".

    Parameters
    ----------
    path : str or Path
        The mission file, UTF-8 (a byte-order mark is allowed). Its stem, made a valid
        name, is the mission's name when the file does not give one.
    overrides : mapping of str to float, optional
        Values for the mission's ``param NAME = ...`` declarations, by name (what
        ``--set NAME=VALUE`` passes); each must be finite and declared. Undeclared
        parameters keep their defaults.

    Returns
    -------
    Mission
        The validated mission, every ``$NAME`` replaced by its parameter's value
        (``Mission.params`` records the values used).

    Raises
    ------
    SpecError
        If the file is missing or unreadable, or the mission is invalid (an undefined
        region, a time off the sampling grid, ...), with file:line:col where known.
    SpecSyntaxError
        If the text does not parse, with file:line:col and a caret.
    StlplanError
        If ``overrides`` names a parameter the mission does not declare (the message
        lists the declared ones) or gives a non-finite value.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise SpecError(f"no such mission file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"cannot read mission file {path}: {exc}") from None
    return loads_mission(text, str(path), default_name=_mission_name(path.stem),
                         overrides=overrides)


def loads_mission(text: str, file: str = "<mission>", default_name: str = "mission",
                  overrides: Mapping[str, float] | None = None) -> Mission:
    """Validate a mission given as text, as ``load_mission`` does for a file.

    Parameters
    ----------
    text : str
        The mission text (the language of grammars/mission.lark).
    file : str, default "<mission>"
        The name shown in error messages (file:line:col).
    default_name : str, default "mission"
        The mission's name when the text does not give one.
    overrides : mapping of str to float, optional
        Values for ``param`` declarations, as in ``load_mission``.

    Returns
    -------
    Mission
        The validated mission.

    Raises
    ------
    SpecError, SpecSyntaxError, StlplanError
        As ``load_mission``.
    """
    return _Assembler(parse_mission_text(text, file, overrides), file, text,
                      default_name).mission()


def _mission_name(stem: str) -> str:
    """Make a file name a mission name the grammar accepts (``my-task`` -> ``my_task``)."""
    name = re.sub(r"\W", "_", stem, flags=re.ASCII) or "mission"
    name = name if not name[0].isdigit() else f"m{name}"
    return f"{name}_" if name in KEYWORDS else name


def _workspace_hint(workspace: Shape) -> str:
    """Describe the workspace's extent in the order ``box()`` takes it."""
    xmin, ymin, xmax, ymax = workspace.bounds()
    return f"the workspace spans x in [{xmin:g}, {xmax:g}], y in [{ymin:g}, {ymax:g}]"


def _magnitude(value: float, loc: Loc | None, what: str) -> float:
    """Return ``value``, refused unless finite and at most ``MAGNITUDE`` in magnitude."""
    if not abs(value) <= MAGNITUDE:
        raise SpecError(f"{what} {value:g} is out of range: numbers in a mission are finite "
                        f"and at most {MAGNITUDE:g} in magnitude", loc)
    return value


def _model_numbers(value, key: str, loc: Loc | None) -> None:
    """Refuse a model parameter's nonzero number outside [1/MAGNITUDE, MAGNITUDE].

    (``mass = 1e-300`` made the MILP's rows infinite; ``mass = 1e300`` made the
    planner call a hovering quadrotor unable to stay anywhere.)
    """
    if isinstance(value, (tuple, list)):
        for v in value:
            _model_numbers(v, key, loc)
    elif isinstance(value, float) and math.isfinite(value) and value != 0 \
            and not 1 / MAGNITUDE <= abs(value) <= MAGNITUDE:
        raise SpecError(f"parameter {key} = {value:g} is out of range: a model's numbers are "
                        f"0 or between {1 / MAGNITUDE:g} and {MAGNITUDE:g} in magnitude", loc)


def _shape(raw: tuple) -> Shape:
    kind, data, loc = raw
    for v in (data if kind == "box" else [*data[0], data[1]] if kind == "circle"
              else [c for p in data for c in p]):
        if math.isfinite(v):
            _magnitude(v, loc, "the shape's number")
    if kind == "box":
        xmin, xmax, ymin, ymax = data
        if not (xmin < xmax and ymin < ymax) or any(math.isinf(v) for v in data):
            raise SpecError("a box needs finite xmin < xmax and ymin < ymax: "
                            "box(xmin, xmax, ymin, ymax)", loc)
        return Shape("box", tuple(data))
    if kind == "circle":
        centre, r = data
        if len(centre) != 2 or not 0 < r < math.inf:
            raise SpecError("a circle is circle((x, y), r) with r > 0", loc)
        shape = Shape("circle", (*centre, r))
        if not shape.polygon.area > 0:      # a radius so small that its polygon is empty
            raise SpecError(f"the circle's radius {r:g} is too small: its polygon has no area",
                            loc)
        return shape
    if any(len(p) != 2 for p in data):
        raise SpecError("polygon vertices are planar points (x, y)", loc)
    if len(data) < 3:
        raise SpecError("a polygon needs at least three vertices", loc)
    shape = Shape("polygon", tuple(data))
    if not shape.polygon.is_valid:
        raise SpecError(f"invalid polygon: {explain_validity(shape.polygon).lower()}", loc,
                        hint="a polygon's edges must not cross (list vertices in order)")
    if shape.polygon.area <= 0:
        raise SpecError("the polygon has no area", loc)
    return shape


class _Assembler:
    def __init__(self, stmts: list[Stmt], file: str, text: str, default_name: str):
        self.stmts, self.file, self.text, self.default_name = stmts, file, text, default_name
        self.eof = Loc(max(1, len(text.rstrip("\n").split("\n"))), 1, file=file, text=text)
        self.names: dict[str, Loc | None] = {}

    def _declare(self, name: str, loc: Loc | None, what: str) -> None:
        if name in KEYWORDS:
            raise SpecError(f"{name!r} is a keyword of the formula language and cannot name "
                            f"a {what}", loc)
        if name in self.names:
            first = self.names[name]
            raise SpecError(f"duplicate name {name!r}: already declared"
                            + (f" at line {first.line}" if first else ""), loc)
        self.names[name] = loc

    def mission(self) -> Mission:
        seen: dict[str, Stmt] = {}
        for s in self.stmts:
            if s.kind in _SINGLE:
                if s.kind in seen:
                    word = "minimize/maximize" if s.kind == "objective" else s.kind
                    first = seen[s.kind].loc
                    raise SpecError(f"a second `{word}` statement (the first is at line "
                                    f"{first.line if first else '?'})", s.loc)
                seen[s.kind] = s
        if "time" not in seen:
            raise SpecError("the mission has no `time step DT horizon T` statement", self.eof)
        if "workspace" not in seen:
            raise SpecError("the mission has no `workspace` statement", self.eof)
        dialect = Dialect.STL
        if "dialect" in seen:
            name, loc = seen["dialect"].args
            try:
                dialect = Dialect.of(name)
            except SpecError as e:
                raise SpecError(e.message, loc) from None
        dt, horizon = self._time(seen["time"])
        workspace = _shape(seen["workspace"].args[0])
        regions = self._regions(workspace)
        agents = self._agents(workspace)
        if not agents:
            raise SpecError("the mission declares no agent", self.eof,
                            hint="agent NAME : MODEL { start (x, y) }")
        formation = (load_formation(seen["formation"], agents, "network" in seen)
                     if "formation" in seen else None)
        following = load_following(self.stmts, agents, self._declare, "network" in seen)
        reqs = self._requirements(regions, agents, dialect, dt, horizon,
                                  formation_signals(formation) | path_signals(following))
        for r in reqs:
            check_signals(r.formula, following)
        objective = self._objective(seen.get("objective"))
        network = self._network(seen.get("network"), seen.get("coordinate"), agents, dt,
                                horizon)
        return Mission(name=seen["mission"].args[0] if "mission" in seen else self.default_name,
                       dialect=dialect, dt=dt, horizon=horizon, workspace=workspace,
                       regions=regions, agents=tuple(agents), requirements=tuple(reqs),
                       objective=objective, options=self._options(), source=self.file,
                       network=network, formation=formation, following=following,
                       params={s.args[0]: s.args[1] for s in self.stmts if s.kind == "param"})

    def _time(self, s: Stmt) -> tuple[float, float]:
        dt, horizon = s.args
        if not 0 < dt < math.inf:
            raise SpecError(f"the time step must be positive, got {dt:g}", s.loc)
        if not 0 < horizon < math.inf:
            raise SpecError(f"the horizon must be positive, got {horizon:g}", s.loc)
        ast.to_steps(horizon, dt, "the horizon", s.loc)
        return dt, horizon

    def _regions(self, workspace: Shape) -> dict[str, Region]:
        out: dict[str, Region] = {}
        room = workspace.polygon
        for s in self.stmts:
            if s.kind == "region":
                name, raw, nloc = s.args
                motion = closed = None
            elif s.kind == "obstacle":
                name, raw, nloc, motion, closed = s.args
            else:
                continue
            self._declare(name, nloc, s.kind)
            shape = _shape(raw)
            # A region is a set and may reach beyond the workspace (the workspace is
            # where the agent may be; stlpy's DoorPuzzle walls do); `in(A)`'s robustness
            # uses the whole region. Only a static one that misses the workspace
            # entirely is refused: nothing could ever be inside it.
            # (a distance, not a buffered workspace: shapely's buffer of a polygon some
            # 1e8 m wide by 1e-9 is empty)
            if motion is None and room.distance(shape.polygon) > _ROOM:
                raise SpecError(f"{s.kind} {name} lies entirely outside the workspace",
                                raw[2], hint=_workspace_hint(workspace))
            if motion is not None and not all(math.isfinite(v) for v in motion):
                raise SpecError("an obstacle's velocity must be finite (metres per time unit)",
                                s.loc)
            for v in motion or ():
                _magnitude(v, s.loc, "the obstacle's velocity")
            windows = None
            if closed:
                for t0, t1, wloc in closed:
                    if not 0 <= t0 <= t1 < math.inf:
                        raise SpecError("a time window is [t0, t1] with 0 <= t0 <= t1", wloc)
                windows = tuple((t0, t1) for t0, t1, _ in closed)
            out[name] = Region(name, shape, s.kind == "obstacle", motion, windows, loc=nloc)
        return out

    def _agents(self, workspace: Shape) -> list[Agent]:
        agents = []
        room = workspace.polygon
        for s in self.stmts:
            if s.kind != "agent":
                continue
            name, model, params, items, nloc, mloc = s.args
            self._declare(name, nloc, "agent")
            pvals = {}
            for key, value, ploc in params:
                if key in pvals:
                    raise SpecError(f"parameter {key} given twice", ploc)
                _model_numbers(value, key, ploc)
                pvals[key] = value
            try:
                full, sig = resolve_model(model, pvals)
            except SpecError as e:
                bad = next((pl for k, _, pl in params if repr(k) in e.message), None)
                raise SpecError(e.message, bad or mloc) from None
            start: dict[str, float] | None = None
            bounds: dict[str, list[Bound]] = {"input": [], "state": []}
            size = 0.0
            once: dict[str, Loc | None] = {}
            for item in items:
                kind = "start" if item.kind.startswith("start") else item.kind
                if kind in ("start", "size"):
                    if kind in once:
                        first = once[kind]
                        raise SpecError(f"a second `{kind}` in agent {name}'s block (the first "
                                        f"is at line {first.line if first else '?'})", item.loc)
                    once[kind] = item.loc
                if item.kind == "start_point":
                    (point,) = item.args
                    axes = [a for a in ("x", "y", "z") if a in sig.states][: len(point)]
                    if len(axes) != len(point):
                        raise SpecError(f"model {model} has no z; give start (x, y)", item.loc)
                    start = {a: _magnitude(v, item.loc, f"the start {a} =")
                             for a, v in zip(axes, point, strict=True)}
                elif item.kind == "start_state":
                    start = {}
                    for key, value, kloc in item.args[0]:
                        if key not in sig.states:
                            raise SpecError(f"{model} has no state {key!r} (its states: "
                                            f"{', '.join(sig.states)})", kloc)
                        if key in start:
                            raise SpecError(f"the start state {key} is given twice", kloc)
                        start[key] = _magnitude(value, kloc, f"the start state {key} =")
                elif item.kind in bounds:
                    names = sig.inputs if item.kind == "input" else sig.states
                    bounds[item.kind] += [self._bound(b, names, sig.constants, item.kind, model)
                                          for b in item.args[0]]
                elif item.kind == "size":
                    size = item.args[0]
                    if not 0 <= size < math.inf:
                        raise SpecError("an agent's size is a radius >= 0 (metres)", item.loc)
                    _magnitude(size, item.loc, "the size")
            if start is None:
                raise SpecError(f"agent {name} has no initial state", nloc,
                                hint="add `start (x, y)` or `start x = ..., y = ...` to its block")
            full_start = {k: float(start.get(k, 0.0)) for k in sig.states}
            if not (math.isfinite(full_start["x"]) and math.isfinite(full_start["y"])
                    and room.distance(Point(full_start["x"], full_start["y"])) <= _ROOM):
                raise SpecError(f"agent {name} starts outside the workspace", nloc,
                                hint=_workspace_hint(workspace))
            for b in bounds["state"]:
                value = sum(c * full_start[n] for c, n in b.terms)
                if not b.lo - 1e-9 <= value <= b.hi + 1e-9:
                    raise SpecError(f"agent {name} starts outside its state bound: it is "
                                    f"{value:g} at the start, not in [{b.lo:g}, {b.hi:g}]",
                                    b.loc, hint="change the start or widen the bound")
            agents.append(Agent(name, model, full, sig, full_start, tuple(bounds["input"]),
                                tuple(bounds["state"]), size, loc=nloc))
        return agents

    def _bound(self, raw: tuple, names: tuple[str, ...], constants, kind: str,
               model: str) -> Bound:
        form, expr, op, c, loc = raw
        terms: dict[str, float] = {}
        offset = 0.0
        for coef, name, nloc in expr:
            _magnitude(coef, nloc, "the coefficient")
            if name in names:
                terms[name] = terms.get(name, 0.0) + coef
            elif name in constants:
                offset += coef * constants[name]
            else:
                raise SpecError(f"{model} has no {kind} {name!r} (its {kind}s: "
                                f"{', '.join(names)}; constants: "
                                f"{', '.join(constants) or 'none'})", nloc)
        if not terms:
            raise SpecError(f"the bound names no {kind}", loc)
        if form == "abs":
            if op not in ("<=", "<", "≤"):
                raise SpecError("write |expr| <= c", loc)
            lo, hi = -c, c
        elif form == "range":
            lo_v, op1, op2, hi_v = op
            if op1 not in ("<=", "<", "≤") or op2 not in ("<=", "<", "≤"):
                raise SpecError("write lo <= expr <= hi", loc)
            lo, hi = lo_v, hi_v
        else:
            lo, hi = (-math.inf, c) if op in ("<=", "<", "≤") else (c, math.inf)
        for v in (lo, hi):
            if math.isfinite(v):
                _magnitude(v, loc, "the bound")
        lo, hi = lo - offset, hi - offset
        for v in (lo, hi):              # with the model's constants (weight = mass * g)
            if math.isfinite(v):
                _magnitude(v, loc, "the bound, with the model's constants,")
        if lo > hi or lo == math.inf or hi == -math.inf:
            raise SpecError(f"empty bound: {lo:g} > {hi:g}" if lo > hi else
                            f"empty bound: nothing is {'>= inf' if lo == math.inf else '<= -inf'}",
                            loc)
        return Bound(tuple((c, n) for n, c in terms.items()), lo, hi, loc=loc)

    def _requirements(self, regions, agents, dialect, dt, horizon,
                      signals: frozenset[str] = frozenset()) -> list[Requirement]:
        reqs: list[Requirement] = []
        labels: dict[str, Loc | None] = {}
        by_name = {a.name: a for a in agents}
        for s in self.stmts:
            if s.kind != "require":
                continue
            label, formula = s.args
            name, lloc = label if label else (f"r{len(reqs) + 1}", s.loc)
            if name in labels:
                raise SpecError(f"duplicate requirement name {name!r}", lloc)
            labels[name] = lloc
            resolved = _resolve(formula, regions, by_name, signals)
            _check_numbers(resolved)
            check_dialect(resolved, dialect)
            h = horizon_steps(resolved, dt)
            if h * dt > horizon + 1e-9:
                raise SpecError(
                    f"the formula looks {h * dt:g} time units ahead ({h} steps) but the mission "
                    f"horizon is {horizon:g} ({round(horizon / dt)} steps)", s.loc,
                    hint="lengthen `time ... horizon` or shorten the intervals")
            reqs.append(Requirement(name, resolved, loc=s.loc))
        if not reqs:
            raise SpecError("the mission has no `require` statement", self.eof)
        return reqs

    def _objective(self, s: Stmt | None) -> Objective:
        if s is None:
            return Objective()
        sense, terms = s.args
        sign = -1.0 if sense == "maximize" else 1.0
        out = []
        for w, name, loc in terms:
            if not math.isfinite(w):
                raise SpecError("objective weights must be finite", loc)
            _magnitude(w, loc, "the weight")
            if name not in OBJECTIVE_TERMS:
                raise SpecError(f"unknown objective term {name!r}; expected one of "
                                f"{', '.join(OBJECTIVE_TERMS)}", loc)
            # effort is a cost (a sum of |u|, or of u^2): maximizing it has no bounded,
            # exact encoding (the MILP's |u| rows would grow without limit)
            if name == "effort" and sign * w < 0:
                raise SpecError(f"effort is a cost and can only be minimized; `{sense} "
                                f"{number(w)} * effort` would maximize it", loc,
                                hint="give effort a weight >= 0 in minimize (<= 0 in maximize)")
            out.append((sign * w, name))
        return Objective(tuple(out), sense, loc=s.loc)

    def _network(self, s: Stmt | None, c: Stmt | None, agents: list[Agent], dt: float,
                 horizon: float) -> Network | None:
        """Check the ``network`` block and ``coordinate`` statement and build them.

        Edges between declared agents written for the block's direction, switch times sorted,
        multiples of dt and within the horizon, a dropout probability in [0, 1].
        """
        if s is None:
            if c is not None:
                raise SpecError("`coordinate` needs a `network` block (who hears whom)", c.loc,
                                hint="network undirected { edges a - b, b - c }")
            return None
        directed, items, _ = s.args
        names = [a.name for a in agents]
        edges: list[tuple[str, str]] = []
        schedule: list[tuple[float, tuple[tuple[str, str], ...]]] = []
        every = window = None
        dropout, seed, delay = 0.0, 0, 0.0
        once: dict[str, Stmt] = {}

        def edge_list(raw) -> tuple[tuple[str, str], ...]:
            out = []
            for a, b, is_directed, aloc, bloc, eloc in raw:
                for n, nloc in ((a, aloc), (b, bloc)):
                    if n not in names:
                        raise SpecError(f"undefined agent {n!r} in the network (agents: "
                                        f"{', '.join(names)})", nloc)
                if a == b:
                    raise SpecError(f"an edge joins two different agents, not {a} to itself",
                                    eloc)
                if is_directed != directed:
                    raise SpecError(
                        f"{'a directed' if directed else 'an undirected'} network's edges are "
                        f"written {a} {'->' if directed else '-'} {b}", eloc)
                out.append((a, b))
            return tuple(out)

        for item in items:
            kind = "switch" if item.kind.startswith("switch") else item.kind
            if kind != "edges":
                if kind in once:
                    first = once[kind].loc
                    raise SpecError(f"a second `{kind}` in the network block (the first is at "
                                    f"line {first.line if first else '?'})", item.loc)
                once[kind] = item
            if item.kind == "edges":
                edges += edge_list(item.args[0])
            elif item.kind == "switch_every":
                every, sets = item.args
                if not 0 < every < math.inf:
                    raise SpecError(f"topologies switch every T > 0 time units, got {every:g}",
                                    item.loc)
                ast.to_steps(every, dt, "the switching period", item.loc)
                if every * (len(sets) - 1) >= horizon - 1e-9:
                    raise SpecError(f"topology {len(sets)} would start at "
                                    f"{every * (len(sets) - 1):g}, not within the horizon "
                                    f"{horizon:g}", item.loc)
                schedule = [(k * every, edge_list(es)) for k, es in enumerate(sets)]
            elif item.kind == "switch_at":
                last = -math.inf
                for t, es, tloc in item.args[0]:
                    if not 0 <= t < horizon:
                        raise SpecError(f"switch time {t:g} is not within the horizon "
                                        f"[0, {horizon:g})", tloc)
                    if t <= last:
                        raise SpecError(f"switch times must be increasing: {t:g} comes after "
                                        f"{last:g}", tloc)
                    ast.to_steps(t, dt, "the switch time", tloc)
                    last = t
                    schedule.append((t, edge_list(es)))
            elif item.kind == "dropout":
                dropout, raw_seed, _ = item.args
                if not 0 <= dropout <= 1:
                    raise SpecError(f"a link drop-out probability is in [0, 1], got {dropout:g}",
                                    item.loc)
                seed = raw_seed or 0
            elif item.kind == "window":
                (window,) = item.args
                if not 0 < window <= horizon:
                    raise SpecError(f"the connectivity window T must be in (0, {horizon:g}] "
                                    f"(the horizon), got {window:g}", item.loc)
                ast.to_steps(window, dt, "the connectivity window", item.loc)
            elif item.kind == "delay":
                (delay,) = item.args
                if not 0 <= delay < horizon:
                    raise SpecError(f"the communication delay is a number of seconds in [0, "
                                    f"{horizon:g}) (the horizon), got {delay:g}", item.loc)
        return Network(directed, tuple(edges), tuple(schedule), every, dropout, seed, window,
                       self._coordination(c, names, horizon), delay, loc=s.loc)

    def _coordination(self, c: Stmt | None, names: list[str], horizon: float) -> Coordination:
        if c is None:
            return Coordination()
        (arrival, interval), leader = c.args
        if arrival == "intervals":
            if not 0 < interval < math.inf:
                raise SpecError(f"arrivals are separated by a positive interval, got "
                                f"{interval:g}", c.loc)
            span = interval * (len(names) - 1)
            if span >= horizon:
                raise SpecError(f"arrivals every {interval:g} for {len(names)} agents span "
                                f"{span:g} time units, not less than the horizon {horizon:g}",
                                c.loc)
        name, pace = None, 1.0
        if leader is not None:
            name, nloc, raw_pace = leader
            if name not in names:
                raise SpecError(f"undefined agent {name!r} as leader (agents: "
                                f"{', '.join(names)})", nloc)
            if raw_pace is not None:
                if not 0 < raw_pace < math.inf:
                    raise SpecError(f"the leader's pace is a positive rate, got {raw_pace:g}",
                                    c.loc)
                pace = _magnitude(raw_pace, c.loc, "the leader's pace")
        return Coordination(arrival, interval, name, pace, loc=c.loc)

    def _options(self) -> dict[str, str | float]:
        out: dict[str, str | float] = {}
        lines: dict[str, Loc | None] = {}
        for s in self.stmts:
            if s.kind != "option":
                continue
            name, value, nloc = s.args
            if name not in OPTIONS:
                raise SpecError(f"unknown option {name!r}; known options: {', '.join(OPTIONS)}",
                                nloc)
            if name in lines:
                first = lines[name]
                raise SpecError(f"a second `option {name}` (the first is at line "
                                f"{first.line if first else '?'})", nloc)
            lines[name] = nloc
            allowed = OPTIONS[name]
            if not isinstance(allowed, tuple):          # a number
                if not isinstance(value, float) or not 0 < value < math.inf:
                    raise SpecError(f"option {name} takes a positive number", s.loc)
            elif value not in allowed:
                raise SpecError(f"option {name} takes one of: "
                                f"{', '.join(str(a).removesuffix('.0') for a in allowed)}", s.loc)
            out[name] = "log-obstacles" if value == "log_obstacles" else value
        return out


def resolve_formula(mission: Mission, formula: ast.Formula) -> ast.Formula:
    """Read ``formula`` in the context of ``mission`` (``--formula`` with ``--spec``).

    Parameters
    ----------
    mission : Mission
        The mission whose agents, regions, signals and dialect apply.
    formula : Formula
        A formula as parsed (``parse_formula``).

    Returns
    -------
    Formula
        The formula with agents made explicit.

    Raises
    ------
    SpecError
        If it names an unknown region, agent or signal, or leaves the mission's
        dialect.
    """
    resolved = _resolve(formula, dict(mission.regions), {a.name: a for a in mission.agents},
                        formation_signals(mission.formation)
                        | path_signals(mission.following))
    check_signals(resolved, mission.following)
    check_dialect(resolved, mission.dialect)
    return resolved


def _check_numbers(f: ast.Formula) -> None:
    """Refuse a formula constant, coefficient, dist threshold or buffer beyond ``MAGNITUDE``."""
    for node in ast.walk(f):
        match node:
            case ast.LinPred(terms, _, rhs):
                for c, _v in terms:
                    _magnitude(c, node.loc, "the coefficient")
                _magnitude(rhs, node.loc, "the constant")
            case ast.Dist(_, _, _, rhs):
                _magnitude(rhs, node.loc, "the distance")
            case ast.InRegion(_, _, buffer):
                _magnitude(buffer, node.loc, "the buffer")


def _agent_of(name: str | None, agents: dict[str, Agent], loc: Loc | None, what: str) -> str:
    if name is None:
        if len(agents) == 1:
            return next(iter(agents))
        raise SpecError(f"{what} names no agent, and the mission has {len(agents)}", loc,
                        hint=f"name one: {', '.join(agents)}")
    if name not in agents:
        raise SpecError(f"undefined agent {name!r} (agents: {', '.join(agents)})", loc)
    return name


def formation_signals(formation) -> frozenset[str]:
    """Return the signals a ``formation`` block adds (none without one).

    Parameters
    ----------
    formation : Formation or None
        The mission's loaded formation block, or None.

    Returns
    -------
    frozenset of str
        The formation signals (``formation_block.SIGNALS``: ``formation_error``, m) that
        ``require`` formulas may then use; empty without a block.
    """
    return frozenset(FORMATION_SIGNALS) if formation is not None else frozenset()


def _resolve(f: ast.Formula, regions: dict[str, Region], agents: dict[str, Agent],
             signals: frozenset[str] = frozenset()) -> ast.Formula:
    """Make every agent explicit and turn region propositions into ``in(agent, R)``."""
    match f:
        case ast.Prop(name):
            if name not in regions:
                raise SpecError(f"undefined name {name!r}: not a region or obstacle", f.loc,
                                hint=f"regions: {', '.join(regions) or 'none'}")
            return ast.InRegion(name, _agent_of(None, agents, f.loc, f"region {name}"),
                                loc=f.loc)
        case ast.InRegion(region, agent):
            if region not in regions:
                raise SpecError(f"undefined region {region!r}", f.loc,
                                hint=f"regions: {', '.join(regions) or 'none'}")
            return replace(f, agent=_agent_of(agent, agents, f.loc, f"in({region})"))
        case ast.Dist(a, b):
            for n in (a, b):
                _agent_of(n, agents, f.loc, "dist")
            if a == b:
                raise SpecError("dist(a, b) needs two different agents", f.loc)
            return f
        case ast.LinPred(terms):
            out = []
            for c, v in terms:
                if v.name in FORMATION_SIGNALS and v.name not in signals:
                    raise SpecError(f"the signal {v.name} is defined by a `formation` block, "
                                    "and the mission has none", f.loc,
                                    hint="formation square(side = 0.6) { ... }")
                if v.name in signals and v.index is None:   # team signal or agent.signal
                    if v.agent is not None:
                        _agent_of(v.agent, agents, f.loc, f"signal {v}")
                    out.append((c, v))
                    continue
                owner = agents[_agent_of(v.agent, agents, f.loc, f"signal {v}")]
                if v.index is not None:
                    raise SpecError(f"name the state instead of indexing it: {owner.name}.<state>"
                                    f" with states {', '.join(owner.states)}", f.loc)
                if v.name not in owner.states and v.name not in owner.inputs:
                    raise SpecError(f"agent {owner.name} ({owner.model}) has no signal "
                                    f"{v.name!r}; states: {', '.join(owner.states)}; inputs: "
                                    f"{', '.join(owner.inputs)}", f.loc)
                out.append((c, ast.Var(v.name, owner.name)))
            return replace(f, terms=tuple(out))
    return ast.map_children(f, lambda c: _resolve(c, regions, agents, signals))
