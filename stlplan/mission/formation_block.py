"""The ``formation`` block of a mission file, checked (called by ``loader.py``).

    formation SHAPE[(PARAM = VALUE)] {
      agents NAME, ...          order in which the shape places the agents (default: all,
                                in declaration order; every agent takes part)
      leader NAME, ...          the agents that know the frame's desired motion (none:
                                leaderless consensus on a common frame)
      offset NAME (x, y)        r_iF in the frame (metres), only with SHAPE = offsets
      frame circle(start = (x, y), heading = TH, speed = V, rate = W)
          | line(start = (x, y), heading = TH, speed = V)
          | waypoints(points = [[x, y], ...], speed = V)
          | plan(agent = NAME, allowance = A)   NAME's trajectory in the plan given by
                                `stlplan formation --frame-plan PLAN.json`; A (metres,
                                default 0.1) the tracking allowance of the clearance check
      gains alpha = A, k = K, gamma = G, damping = C
      lookahead D               metres ahead of a unicycle's axle that is steered
    }

Shapes (frame coordinates, x forward, y to the left; agents in ``agents`` order):
``square(side)`` four corners at angles pi - (2j - 1) pi / 4 (j = 1..4) and distance
side / sqrt(2); ``triangle(side)`` three corners of an equilateral triangle, the first
ahead; ``line(spacing)`` abreast along y, the first on the left; ``circle(radius)``
evenly around; ``point`` everyone at the origin (rendezvous); ``offsets`` one
``offset`` line per agent; ``attitude`` rigid-body attitude consensus (agents of the
model ``rigid_body``, leaderless: Ren's torque law with gains k and damping,
``stlplan.dynamics.rigid_body``; ``formation_error`` is then the largest angle, rad,
between two attitudes). Every mistake is a ``SpecError`` at its file:line:col.
"""

from __future__ import annotations

import math
from typing import Any

from stlplan.errors import SpecError
from stlplan.mission.model import MAGNITUDE, Agent, Formation, FormationFrame
from stlplan.source import Loc

#: shape -> (its parameter or None, the number of agents it needs or None: any)
SHAPES: dict[str, tuple[str | None, int | None]] = {
    "square": ("side", 4), "triangle": ("side", 3), "line": ("spacing", None),
    "circle": ("radius", None), "point": (None, None), "offsets": (None, None),
    "attitude": (None, None)}
#: gain -> default (1/s): tracking alpha, coupling k, estimation gamma, damping
GAINS: dict[str, float] = {"alpha": 1.0, "k": 1.0, "gamma": 1.0, "damping": 2.0}
#: frame kind -> its arguments (required ones first in the message)
FRAME_ARGS: dict[str, tuple[str, ...]] = {
    "circle": ("start", "heading", "speed", "rate"), "line": ("start", "heading", "speed"),
    "waypoints": ("points", "speed"), "plan": ("agent", "allowance")}
#: metres: the default tracking allowance of a planned frame (``plan(allowance = A)``)
ALLOWANCE = 0.1
MODELS = ("single_integrator", "double_integrator", "unicycle")
#: the signals a formation adds to the formula language: team-wide and per agent
SIGNALS = ("formation_error",)


def shape_offsets(shape: str, value: float, n: int) -> list[tuple[float, float]]:
    """Return the offsets r_iF (metres) of a named shape for n agents.

    Parameters
    ----------
    shape : str
        The shape's name (a key of ``SHAPES``); ``point``, ``offsets`` and ``attitude``
        give the origin for everyone.
    value : float
        The shape's parameter: side (square, triangle), spacing (line) or radius (circle),
        m; ignored by the others.
    n : int
        The number of agents (used by ``line``, ``circle`` and the origin shapes; a square
        always gives 4 offsets and a triangle 3).

    Returns
    -------
    list of tuple of float
        The offsets (x forward, y left) in the frame, m, in ``agents`` order (see the
        module docstring).
    """
    if shape == "square":
        r = value / math.sqrt(2)
        return [(r * math.cos(math.pi - (2 * j - 1) * math.pi / 4),
                 r * math.sin(math.pi - (2 * j - 1) * math.pi / 4)) for j in range(1, 5)]
    if shape == "triangle":
        r = value / math.sqrt(3)
        return [(r * math.cos(2 * math.pi * j / 3), r * math.sin(2 * math.pi * j / 3))
                for j in range(3)]
    if shape == "line":
        return [(0.0, ((n - 1) / 2 - i) * value) for i in range(n)]
    if shape == "circle":
        return [(value * math.cos(2 * math.pi * i / n), value * math.sin(2 * math.pi * i / n))
                for i in range(n)]
    return [(0.0, 0.0)] * n


def _positive(v, what: str, loc: Loc | None, zero: bool = False) -> float:
    ok = isinstance(v, float) and math.isfinite(v) and (v >= 0 if zero else v > 0)
    if not ok:
        raise SpecError(f"{what} must be a {'number >= 0' if zero else 'positive number'}, "
                        f"got {v!r}", loc)
    return _in_range(v, what, loc)


def _in_range(v: float, what: str, loc: Loc | None) -> float:
    if abs(v) > MAGNITUDE:
        raise SpecError(f"{what} {v:g} is out of range: numbers in a mission are finite and "
                        f"at most {MAGNITUDE:g} in magnitude", loc)
    return v


def _frame(kind: str, args: tuple, kloc: Loc | None, loc: Loc | None) -> FormationFrame:
    if kind not in FRAME_ARGS:
        raise SpecError(f"unknown frame motion {kind!r}; expected one of "
                        f"{', '.join(FRAME_ARGS)}", kloc,
                        hint="frame circle(start = (0, 0), heading = 0, speed = 0.1, "
                             "rate = -0.05)")
    got: dict[str, Any] = {}
    for name, value, nloc in args:
        if name not in FRAME_ARGS[kind]:
            raise SpecError(f"frame {kind} takes {', '.join(FRAME_ARGS[kind])}; not {name!r}",
                            nloc)
        if name in got:
            raise SpecError(f"frame argument {name} given twice", nloc)
        if name == "start":
            if not (isinstance(value, tuple) and len(value) == 2
                    and all(math.isfinite(c) for c in value)):
                raise SpecError("start is a planar point (x, y)", nloc)
            for c in value:
                _in_range(c, "the frame's start coordinate", nloc)
        elif name == "agent":
            if not isinstance(value, str):
                raise SpecError("agent is the name of the plan's agent whose trajectory the "
                                "frame follows, e.g. agent = frame", nloc)
        elif name == "points":
            if not (isinstance(value, tuple) and len(value) >= 2 and all(
                    isinstance(p, tuple) and len(p) == 2 and all(
                        isinstance(c, float) and math.isfinite(c) for c in p)
                    for p in value)):
                raise SpecError("points is a list of at least two points [[x, y], ...]", nloc)
            value = tuple((_in_range(float(p[0]), "a frame waypoint's x", nloc),
                           _in_range(float(p[1]), "a frame waypoint's y", nloc)) for p in value)
            if any(math.dist(a, b) <= 0 for a, b in zip(value, value[1:], strict=False)):
                raise SpecError("consecutive waypoints must differ", nloc)
        elif not (isinstance(value, float) and math.isfinite(value)):
            raise SpecError(f"frame argument {name} is a finite number, got {value!r}", nloc)
        else:
            _in_range(value, f"frame argument {name}", nloc)
        got[name] = value
    if kind == "plan":
        if "agent" not in got:
            raise SpecError("frame plan needs agent = NAME (the plan's agent the frame "
                            "follows)", loc, hint="frame plan(agent = frame, allowance = 0.1)")
        return FormationFrame(kind, agent=got["agent"], allowance=_positive(
            got.get("allowance", ALLOWANCE), "the allowance (metres)", loc, zero=True))
    if "speed" not in got:
        raise SpecError(f"frame {kind} needs speed = V (m/s)", loc)
    _positive(got["speed"], "the frame's speed", loc, zero=kind != "waypoints")
    if kind == "circle" and not got.get("rate"):
        raise SpecError("frame circle needs a nonzero rate = W (rad/s; negative turns "
                        "clockwise); use frame line for a straight motion", loc)
    if kind == "waypoints":
        pts = got["points"] if "points" in got else None
        if pts is None:
            raise SpecError("frame waypoints needs points = [[x, y], ...]", loc)
        return FormationFrame(kind, pts[0], 0.0, float(got["speed"]), 0.0, pts)
    return FormationFrame(kind, tuple(got.get("start", (0.0, 0.0))),
                          float(got.get("heading", 0.0)), float(got["speed"]),
                          float(got.get("rate", 0.0)))


def _names(raw, known: list[str], what: str, seen: set[str]) -> list[str]:
    out = []
    for name, nloc in raw:
        if name not in known:
            raise SpecError(f"undefined agent {name!r} {what} (agents: {', '.join(known)})",
                            nloc)
        if name in seen:
            raise SpecError(f"agent {name} is listed twice {what}", nloc)
        seen.add(name)
        out.append(name)
    return out


def load_formation(stmt, agents: list[Agent], has_network: bool) -> Formation:
    """Check the ``formation`` statement ``stmt`` (a ``parser.Stmt``) and build it.

    ``has_network``: the mission has a ``network`` block.

    Parameters
    ----------
    stmt : parser.Stmt
        The ``formation`` statement: args (shape, params, items, location of the shape).
    agents : list of Agent
        The mission's agents, in declaration order.
    has_network : bool
        Whether the mission has a ``network`` block (a formation needs one).

    Returns
    -------
    Formation
        The checked block: offsets in m, gains in 1/s, lookahead in m.

    Raises
    ------
    SpecError
        At its file:line:col for every mistake: unknown shape, parameter, frame or gain;
        a missing network, parameter, offset or agent; a wrong number of agents; leaders
        without a frame or a frame without leaders; agents of a model the formation
        controller does not simulate.
    """
    shape, params, items, sloc = stmt.args
    names = [a.name for a in agents]
    if shape not in SHAPES:
        raise SpecError(f"unknown formation shape {shape!r}; expected one of "
                        f"{', '.join(SHAPES)}", sloc,
                        hint="formation square(side = 0.6) { ... }")
    pname, needs = SHAPES[shape]
    value = 0.0
    for key, v, ploc in params:
        if key != pname:
            raise SpecError(f"formation {shape} takes "
                            f"{f'({pname} = ...)' if pname else 'no parameters'}, not {key!r}",
                            ploc)
        value = _positive(v, f"the {shape}'s {pname}", ploc)
    if pname and not params:
        raise SpecError(f"formation {shape} needs its {pname}: {shape}({pname} = ...)", sloc)
    if not has_network:
        raise SpecError("a formation needs a `network` block (who hears whom: the "
                        "estimation and interaction graph)", stmt.loc,
                        hint="network undirected { edges r1 - r2, r2 - r3 }")
    order, leaders, offsets = None, [], {}
    frame, gains, lookahead = None, dict(GAINS), 0.15
    once: dict[str, Any] = {}
    for item in items:
        if item.kind != "offset":
            if item.kind in once:
                raise SpecError(f"a second `{item.kind}` in the formation block", item.loc)
            once[item.kind] = item
        if item.kind == "agents":
            order = _names(item.args[0], names, "in the formation", set())
        elif item.kind == "leaders":
            leaders = _names(item.args[0], names, "as leader", set())
        elif item.kind == "offset":
            name, point, nloc = item.args
            _names([(name, nloc)], names, "in the offset", set())
            if shape != "offsets":
                raise SpecError(f"the shape {shape} places every agent; write "
                                "`formation offsets { ... }` to place them yourself", item.loc)
            if name in offsets:
                raise SpecError(f"agent {name} has two offsets", item.loc)
            if len(point) != 2:
                raise SpecError("an offset is a planar point (x, y) in metres", item.loc)
            offsets[name] = (_in_range(float(point[0]), "the offset's x", item.loc),
                             _in_range(float(point[1]), "the offset's y", item.loc))
        elif item.kind == "frame":
            kind, args, kloc = item.args
            frame = _frame(kind, args, kloc, item.loc)
        elif item.kind == "gains":
            given: set[str] = set()
            for key, v, gloc in item.args[0]:
                if key not in GAINS:
                    raise SpecError(f"unknown formation gain {key!r}; the gains are "
                                    f"{', '.join(GAINS)}", gloc)
                if key in given:
                    raise SpecError(f"gain {key} given twice", gloc)
                given.add(key)
                gains[key] = _positive(v, f"gain {key}", gloc, zero=key != "damping")
        elif item.kind == "lookahead":
            lookahead = _positive(item.args[0], "the lookahead d (metres)", item.loc)
    order = order or names
    if len(order) != len(names):
        missing = [n for n in names if n not in order]
        raise SpecError(f"every agent takes part in the formation; missing: "
                        f"{', '.join(missing)}", once["agents"].loc)
    if needs is not None and len(order) != needs:
        raise SpecError(f"formation {shape} places {needs} agents, the team has "
                        f"{len(order)}", sloc)
    if shape == "offsets":
        missing = [n for n in order if n not in offsets]
        if missing:
            raise SpecError(f"formation offsets needs an `offset NAME (x, y)` for "
                            f"{', '.join(missing)}", stmt.loc)
    else:
        offsets = dict(zip(order, shape_offsets(shape, value, len(order)), strict=True))
    if shape == "attitude":
        for a in agents:
            if a.model != "rigid_body":
                raise SpecError(f"formation attitude aligns rigid bodies; {a.name} is "
                                f"{a.model}", a.loc,
                                hint=f"agent {a.name} : rigid_body {{ start q0 = 1 }}")
        if leaders or frame is not None:
            raise SpecError("attitude consensus is leaderless and has no frame: drop "
                            "`leader` and `frame`", (once.get("leaders") or once["frame"]).loc)
        return Formation(shape, tuple(order), {n: (0.0, 0.0) for n in order}, (), None,
                         gains, lookahead, value, loc=stmt.loc)
    if leaders and frame is None:
        raise SpecError("leaders follow the frame's desired motion: add `frame circle(...)`, "
                        "`frame line(...)`, `frame waypoints(...)` or `frame plan(...)`",
                        once["leaders"].loc)
    if frame is not None and not leaders:
        raise SpecError("the frame's motion is known only to leaders: add `leader NAME`",
                        once["frame"].loc)
    for a in agents:
        if a.model not in MODELS or a.params.get("dim", 2) != 2:
            raise SpecError(f"formation control simulates planar {', '.join(MODELS)} "
                            f"agents; {a.name} is {a.model}", a.loc)
    return Formation(shape, tuple(order), {n: offsets[n] for n in order}, tuple(leaders),
                     frame, gains, lookahead, value, loc=stmt.loc)


def formation_signal_in(formula) -> str | None:
    """Return the first formation signal ``formula`` reads, or None.

    The formation signals are ``formation_error`` and ``a.formation_error``; formulas
    that read one are judged on executed formation runs
    (``stlplan formation``), not planned for.

    Parameters
    ----------
    formula : stlplan.logic.ast.Formula
        A resolved formula.

    Returns
    -------
    str or None
        The first formation signal it reads, as written (``formation_error`` or
        ``a.formation_error``), or None when it reads none.
    """
    from stlplan.logic import ast
    for f in ast.walk(formula):
        if isinstance(f, ast.LinPred):
            for _, v in f.terms:
                if v.name in SIGNALS:
                    return str(v)
    return None
