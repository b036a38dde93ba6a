"""Paths, path following and ``coordinate paths`` in a mission file, checked.

Called by ``loader.py``; the simulation is ``stlplan.control.coordinated_paths``.

    path P1 = line((0, 0), (50, 0))                   a segment
    path A  = arc((cx, cy), R, A0, A1)                polar angles A0 -> A1 (rad;
                                                      counterclockwise when A1 > A0)
    path C1 = circle((0, 0), 10) [clockwise]          closed; starts heading east
    path W  = waypoints((0, 0), (10, 0), (10, 10)) [radius R]   corners rounded (m)
    path B  = bezier((0, 0), (5, 0), (10, 5))         control points (smooth planner)
    agent a1 : auv(...) { start x = 0, y = -2, psi = 0, u = 1  follow P1 at 1.5 }
    agent a2 : auv { start (0, 5)  track P2 at 1.5 from 0 }     s_d(t) = 0 + 1.5 t
    coordinate paths [offsets a1 = 0, a2 = 0.1] [leader a1 | reference | consensus [gain K]]

``coordinate paths`` without a mode means ``consensus`` (it needs the ``network``
block). The requirements may use the signals ``path_error(a)`` (also written
``a.path_error``: the distance, metres, from agent a to its path),
``tracking_error(a)`` for a ``track`` agent (|s_d(t) - s|, metres) and
``coordination_error`` (the team's spread in normalised along-path distance). Every
mistake is a ``SpecError`` at its file:line:col.
"""

from __future__ import annotations

import math

from stlplan.errors import SpecError, StlplanError
from stlplan.logic import ast
from stlplan.mission.model import MAGNITUDE, Agent, PathAssignment, PathFollowing
from stlplan.mission.parser import Stmt
from stlplan.source import Loc

AGENT_SIGNALS = ("path_error", "tracking_error")
TEAM_SIGNALS = ("coordination_error",)
#: the signals path following adds to the formula language
SIGNALS = AGENT_SIGNALS + TEAM_SIGNALS
MODELS = ("auv",)


def _finite(v: float, what: str, loc: Loc | None, positive: bool = False) -> float:
    if not math.isfinite(v) or (positive and v <= 0):
        raise SpecError(f"{what} must be a {'positive' if positive else 'finite'} number, "
                        f"got {v:g}", loc)
    if abs(v) > MAGNITUDE:
        raise SpecError(f"{what} {v:g} is out of range: numbers in a mission are finite and "
                        f"at most {MAGNITUDE:g} in magnitude", loc)
    return v


def _planar(p: tuple, loc: Loc | None) -> tuple[float, float]:
    if len(p) != 2:
        raise SpecError("path points are planar: (x, y)", loc)
    return (_finite(p[0], "a coordinate", loc), _finite(p[1], "a coordinate", loc))


def path_text(raw: tuple) -> str:
    """Return the canonical text of a parsed path shape (for ``stlplan fmt``).

    Parameters
    ----------
    raw : tuple
        The parser's path shape ``(kind, data, loc)`` (``MissionBuilder.path_line`` ...
        ``path_bezier``).

    Returns
    -------
    str
        Its mission-language text (``line(...)``, ``circle(...) clockwise``, ...).
    """
    from stlplan.logic.printer import number
    kind, data, _ = raw

    def pt(p: tuple) -> str:
        return "(" + ", ".join(number(v) for v in p) + ")"
    if kind == "line":
        return f"line({pt(data[0])}, {pt(data[1])})"
    if kind == "arc":
        return f"arc({pt(data[0])}, " + ", ".join(number(v) for v in data[1:]) + ")"
    if kind == "circle":
        return (f"circle({pt(data[0])}, {number(data[1])})"
                + (" clockwise" if data[2] == "clockwise" else ""))
    if kind == "waypoints":
        return (f"waypoints({', '.join(pt(p) for p in data[0])})"
                + (f" radius {number(data[1])}" if data[1] is not None else ""))
    return f"bezier({', '.join(pt(p) for p in data[0])})"


def build_path(raw: tuple):
    """Build the ``stlplan.control.paths.Path`` of a parsed path shape; SpecError at its loc.

    Parameters
    ----------
    raw : tuple
        The parser's path shape ``(kind, data, loc)``: points in m, radii in m, angles
        in rad.

    Returns
    -------
    stlplan.control.paths.Path
        The path, parametrised by arc length (m).

    Raises
    ------
    SpecError
        At the shape's location for a non-planar point, a non-finite number, a radius
        that is not positive, or any error of the path's constructor.
    """
    from stlplan.control import paths
    kind, data, loc = raw
    try:
        if kind == "line":
            return paths.line(_planar(data[0], loc), _planar(data[1], loc))
        if kind == "arc":
            centre, r, a0, a1 = data
            return paths.arc(_planar(centre, loc), _finite(r, "an arc's radius", loc, True),
                             _finite(a0, "an angle", loc), _finite(a1, "an angle", loc))
        if kind == "circle":
            centre, r, orientation = data
            return paths.circle(_planar(centre, loc), _finite(r, "a circle's radius", loc, True),
                                clockwise=orientation == "clockwise")
        if kind == "waypoints":
            points, radius = data
            if radius is not None:
                _finite(radius, "the corner radius", loc, True)
            return paths.waypoints([_planar(p, loc) for p in points], radius)
        return paths.bezier([_planar(p, loc) for p in data[0]])
    except StlplanError as e:
        raise SpecError(e.message, loc) from None


def load_following(stmts: list[Stmt], agents: list[Agent], declare, has_network: bool
                   ) -> PathFollowing | None:
    """Check the mission's paths, ``follow``/``track`` items and ``coordinate paths``.

    None when it has none. ``declare(name, loc, what)`` claims a
    name in the mission's namespace.

    Parameters
    ----------
    stmts : list of Stmt
        The mission's statements (``parser.parse_mission_text``).
    agents : list of Agent
        The loaded agents.
    declare : callable
        ``declare(name, loc, what)``: claims a path's name (SpecError when taken).
    has_network : bool
        Whether the mission has a ``network`` block (``consensus`` needs one).

    Returns
    -------
    PathFollowing or None
        The paths, who follows which, and the coordination mode, offsets and gain
        (1/s); None when the mission has no path and no ``coordinate paths``.

    Raises
    ------
    SpecError
        At its file:line:col: an unused or undefined path, an agent following two paths
        or of a model other than ``auv``, a non-positive speed, ``coordinate paths``
        together with ``coordinate arrival`` or with fewer than two followers, an offset
        for a non-follower or given twice, a leader that follows no path, ``consensus``
        without a network.
    """
    paths, texts = {}, {}
    for s in stmts:
        if s.kind == "path":
            name, raw, nloc = s.args
            declare(name, nloc, "path")
            paths[name], texts[name] = build_path(raw), path_text(raw)
    by_name = {a.name: a for a in agents}
    assignments = _assignments(stmts, by_name, paths)
    coord = next((s for s in stmts if s.kind == "coordinate_paths"), None)
    if not paths and coord is None:
        return None
    unused = [p for p in paths if p not in {a.path for a in assignments.values()}]
    if unused:
        s = next(s for s in stmts if s.kind == "path" and s.args[0] == unused[0])
        raise SpecError(f"no agent follows path {unused[0]}", s.args[2],
                        hint=f"add `follow {unused[0]} at SPEED` to an agent's block")
    if coord is None:
        return PathFollowing(paths, assignments, texts=texts)
    if any(s.kind == "coordinate" for s in stmts):
        raise SpecError("a mission coordinates either arrivals or paths, not both", coord.loc)
    if len(assignments) < 2:
        raise SpecError("`coordinate paths` needs at least two agents that follow paths",
                        coord.loc)
    offsets = {}
    for name, value, nloc in coord.args[0]:
        if name not in assignments:
            raise SpecError(f"{name!r} follows no path (followers: "
                            f"{', '.join(assignments)})", nloc)
        if name in offsets:
            raise SpecError(f"the offset of {name} is given twice", nloc)
        offsets[name] = _finite(value, "an along-path offset", nloc)
    mode, arg, mloc = coord.args[1] or ("consensus", None, coord.loc)
    leader, gain = None, 0.5
    if mode == "leader":
        if arg not in assignments:
            raise SpecError(f"the leader {arg!r} follows no path (followers: "
                            f"{', '.join(assignments)})", mloc)
        leader = arg
    if mode == "consensus":
        if not has_network:
            raise SpecError("consensus on the path parameters needs a `network` block (who "
                            "hears whom)", coord.loc,
                            hint="network undirected { edges a1 - a2, a2 - a3 }, or write "
                                 "`coordinate paths ... leader NAME` or `... reference`")
        gain = 0.5 if arg is None else _finite(arg, "the consensus gain", mloc, True)
    return PathFollowing(paths, assignments, mode, leader, offsets, gain, texts, loc=coord.loc)


def _assignments(stmts: list[Stmt], agents: dict[str, Agent], paths: dict
                 ) -> dict[str, PathAssignment]:
    """Each agent's ``follow``/``track`` item, checked."""
    from stlplan.dynamics.auv import AUVParams
    out: dict[str, PathAssignment] = {}
    for s in stmts:
        if s.kind != "agent":
            continue
        agent = agents[s.args[0]]
        for item in s.args[3]:
            if item.kind not in ("follow", "track"):
                continue
            path, speed, s0, ploc = item.args
            if agent.name in out:
                raise SpecError(f"agent {agent.name} already follows path "
                                f"{out[agent.name].path}", item.loc)
            if path not in paths:
                raise SpecError(f"undefined path {path!r}", ploc,
                                hint=f"paths: {', '.join(paths) or 'none'} (declare it "
                                     f"with `path {path} = line((x, y), (x, y))`)")
            if agent.model not in MODELS:
                raise SpecError(f"agent {agent.name} is a {agent.model}; path following "
                                f"is for the models {', '.join(MODELS)}", item.loc)
            try:
                AUVParams.of(agent.params)
            except StlplanError as e:
                raise SpecError(e.message, agent.loc) from None
            _finite(speed, "the along-path speed (m/s)", item.loc, True)
            out[agent.name] = PathAssignment(path, speed, item.kind == "track",
                                             0.0 if s0 is None else
                                             _finite(s0, "the start arc length", item.loc),
                                             loc=item.loc)
    return out


def path_signals(following: PathFollowing | None) -> frozenset[str]:
    """Return the signals path following adds.

    None without paths; coordination_error only with a ``coordinate paths`` statement.

    Parameters
    ----------
    following : PathFollowing or None
        The mission's path following, or None.

    Returns
    -------
    frozenset of str
        ``path_error`` and ``tracking_error`` (m), plus ``coordination_error`` when the
        paths are coordinated; empty without path following.
    """
    if following is None:
        return frozenset()
    return frozenset(AGENT_SIGNALS + (TEAM_SIGNALS if following.mode != "none" else ()))


def check_signals(f: ast.Formula, following: PathFollowing | None) -> None:
    """Check the path signals a formula names (SpecError otherwise).

    ``path_error`` names an agent that follows a path; ``coordination_error`` names
    none (it is the team's).

    Parameters
    ----------
    f : stlplan.logic.ast.Formula
        A resolved requirement's formula (checked with all its subformulas).
    following : PathFollowing or None
        The mission's path following, or None.

    Raises
    ------
    SpecError
        At the predicate: ``path_error``/``tracking_error`` of an agent that follows no
        path, ``tracking_error`` of a ``follow`` (untimed) agent, or
        ``coordination_error`` written with an agent.
    """
    if isinstance(f, ast.LinPred):
        for _, v in f.terms:
            if v.name in AGENT_SIGNALS and (following is None or v.agent not in
                                           following.assignments):
                who = ", ".join(following.assignments) if following else "none"
                raise SpecError(f"{v.name}(AGENT) needs an agent that follows a path "
                                f"(followers: {who})", f.loc)
            if (v.name == "tracking_error" and following is not None and v.agent is not None
                    and not following.assignments[v.agent].track):
                raise SpecError(f"tracking_error({v.agent}) needs `track PATH at V` in the "
                                f"agent's block (it follows its path without a timing)",
                                f.loc)
            if v.name in TEAM_SIGNALS and v.agent is not None:
                raise SpecError(f"{v.name} is the team's signal; write it without an agent",
                                f.loc)
    for c in ast.children(f):
        check_signals(c, following)
