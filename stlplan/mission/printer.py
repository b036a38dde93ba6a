"""The canonical text of a mission (``stlplan fmt``).

One statement per line, in a fixed order, with names made explicit. It loads back to an
equal Mission.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from stlplan.logic.printer import number, to_text
from stlplan.mission.geometry import Region, Shape
from stlplan.mission.model import Agent, Bound, Formation, Mission, Network


def shape_text(s: Shape) -> str:
    """Return the canonical text of a shape (``box(...)``, ``circle(...)``, ...).

    Parameters
    ----------
    s : Shape
        The shape (m).

    Returns
    -------
    str
        Its mission-language text, each number the shortest text that reads back to the
        same float (``stlplan.logic.printer.number``).
    """
    if s.kind == "box":
        return f"box({', '.join(number(v) for v in s.data)})"
    if s.kind == "circle":
        cx, cy, r = s.data
        return f"circle(({number(cx)}, {number(cy)}), {number(r)})"
    return "polygon(" + ", ".join(f"({number(x)}, {number(y)})" for x, y in s.data) + ")"


def _value(v) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return number(float(v))


def _bound(b: Bound, constants: Mapping[str, float] | None = None) -> str:
    expr = ""
    for k, (c, name) in enumerate(b.terms):
        mag = "" if abs(c) == 1 else f"{number(abs(c))} * "
        sign = ("-" if c < 0 else "") if k == 0 else (" - " if c < 0 else " + ")
        expr += f"{sign}{mag}{name}"
    centre = _centre(b.lo, b.hi, constants or {})
    if centre is not None:
        return f"|{expr}{centre}| <= {number((b.hi - b.lo) / 2)}"
    if math.isinf(b.lo):
        return f"{expr} <= {number(b.hi)}"
    if math.isinf(b.hi):
        return f"{expr} >= {number(b.lo)}"
    return f"{number(b.lo)} <= {expr} <= {number(b.hi)}"


def _centre(lo: float, hi: float, constants: Mapping[str, float]) -> str | None:
    """Write a bound symmetric about its centre c so that it reads back exactly.

    As the loader expands it: ``""`` for c = 0 (``|M1| <= 0.5``) and `` - weight`` when c is the
    model's constant ``weight`` (``|thrust - weight| <= 5``, not the float noise of
    ``4.8100000000000005 <= thrust <= 14.81``); None otherwise.
    """
    if math.isinf(lo) or math.isinf(hi) or hi <= lo:
        return None
    c, r = (lo + hi) / 2, (hi - lo) / 2
    if c == 0 and -r == lo and r == hi:
        return ""
    for name, v in constants.items():
        if v == c and -r + v == lo and r + v == hi:
            return f" - {name}"
    return None


def _region(r: Region) -> str:
    line = f"{'obstacle' if r.obstacle else 'region'} {r.name} = {shape_text(r.shape)}"
    if r.velocity:
        line += f" moving ({number(r.velocity[0])}, {number(r.velocity[1])})"
    if r.closed:
        line += " closed during " + ", ".join(f"[{number(a)}, {number(b)}]" for a, b in r.closed)
    return line


def _agent(a: Agent) -> list[str]:
    params = ", ".join(f"{k} = {_value(v)}" for k, v in a.params.items())
    lines = [f"agent {a.name} : {a.model}({params}) {{"]
    nonzero = {k: v for k, v in a.start.items() if v != 0 or k in ("x", "y")}
    lines.append("  start " + ", ".join(f"{k} = {number(v)}" for k, v in nonzero.items()))
    if a.input_bounds:
        lines.append("  input " + ", ".join(_bound(b, a.signature.constants)
                                             for b in a.input_bounds))
    if a.state_bounds:
        lines.append("  state " + ", ".join(_bound(b, a.signature.constants)
                                             for b in a.state_bounds))
    if a.size:
        lines.append(f"  size {number(a.size)}")
    return lines + ["}"]


def _network(net: Network, arrival: bool = True) -> list[str]:
    """Write the ``network`` block, and the ``coordinate arrival`` statement.

    The latter unless ``arrival`` is False (the mission coordinates paths instead).
    """
    op = " -> " if net.directed else " - "

    def edges(es) -> str:
        return ", ".join(f"{a}{op}{b}" for a, b in es)

    lines = [f"network {'directed' if net.directed else 'undirected'} {{"]
    if net.edges:
        lines.append(f"  edges {edges(net.edges)}")
    if net.schedule and net.every is not None:
        lines.append(f"  switch every {number(net.every)} among "
                     + ", ".join(f"{{{edges(es)}}}" for _, es in net.schedule))
    elif net.schedule:
        lines.append("  switch at " + ", ".join(f"{number(t)} {{{edges(es)}}}"
                                                for t, es in net.schedule))
    if net.dropout or net.seed:
        lines.append(f"  dropout {number(net.dropout)} seed {net.seed}")
    if net.window is not None:
        lines.append(f"  window {number(net.window)}")
    if net.delay:
        lines.append(f"  delay {number(net.delay)}")
    c = net.coordination
    if not arrival:
        return lines + ["}"]
    when = "simultaneous" if c.arrival == "simultaneous" else f"every {number(c.interval)}"
    lead = "" if c.leader is None else f" leader {c.leader} pace {number(c.pace)}"
    return lines + ["}", f"coordinate arrival {when}{lead}"]


def _formation(f: Formation) -> list[str]:
    """Write the ``formation`` block (stlplan.mission.formation_block), every default written."""
    from stlplan.mission.formation_block import SHAPES
    pname = SHAPES[f.shape][0]
    head = f"formation {f.shape}" + (f"({pname} = {number(f.size)})" if pname else "")
    lines = [head + " {", "  agents " + ", ".join(f.agents)]
    if f.leaders:
        lines.append("  leader " + ", ".join(f.leaders))
    if f.shape == "offsets":
        lines += [f"  offset {a} ({number(x)}, {number(y)})" for a, (x, y) in f.offsets.items()]
    fr = f.frame
    if fr is not None:
        if fr.kind == "plan":
            args = [f"agent = {fr.agent}", f"allowance = {number(fr.allowance)}"]
        elif fr.kind == "waypoints":
            args = [f"points = {_value(fr.points)}"]
        else:
            args = [f"start = ({number(fr.start[0])}, {number(fr.start[1])})",
                    f"heading = {number(fr.heading)}"]
        if fr.kind != "plan":
            args.append(f"speed = {number(fr.speed)}")
        if fr.kind == "circle":
            args.append(f"rate = {number(fr.rate)}")
        lines.append(f"  frame {fr.kind}({', '.join(args)})")
    lines.append("  gains " + ", ".join(f"{k} = {number(v)}" for k, v in f.gains.items()))
    lines.append(f"  lookahead {number(f.lookahead)}")
    return lines + ["}"]


def mission_text(m: Mission) -> str:
    """Return the canonical text of mission ``m`` (what ``stlplan fmt`` prints).

    Parameters
    ----------
    m : Mission
        The mission.

    Returns
    -------
    str
        One statement per line in a fixed order, names explicit, every default
        written; it loads back to an equal Mission.
    """
    out = [f"mission {m.name}", f"dialect {m.dialect.value}",
           f"time step {number(m.dt)} horizon {number(m.horizon)}", "",
           f"workspace {shape_text(m.workspace)}"]
    out += [_region(r) for r in m.regions.values()]
    f = m.following
    if f is not None:
        out += [f"path {name} = {text}" for name, text in f.texts.items()]
    out.append("")
    for a in m.agents:
        job = f.assignments.get(a.name) if f is not None else None
        lines = _agent(a)
        if job is not None:     # `follow` / `track` (stlplan.mission.path_block)
            lines.insert(-1, f"  {'track' if job.track else 'follow'} {job.path} at "
                         f"{number(job.speed)}" + (f" from {number(job.s0)}" if job.track else ""))
        out += lines
    out.append("")
    out += [f"require {r.name}: {to_text(r.formula)}" for r in m.requirements]
    if m.objective.terms:
        sign = -1.0 if m.objective.sense == "maximize" else 1.0
        terms = ""
        for k, (w, t) in enumerate(m.objective.terms):
            w *= sign
            if k == 0:   # the grammar has no leading minus: write the weight out
                terms += (f"{number(w)} * " if w != 1 else "") + t
            else:
                mag = "" if abs(w) == 1 else f"{number(abs(w))} * "
                terms += (" - " if w < 0 else " + ") + mag + t
        out.append(f"{m.objective.sense} {terms}")
    if m.network is not None:
        out += _network(m.network, arrival=f is None or f.mode == "none")
    if m.formation is not None:
        out += _formation(m.formation)
    if f is not None and f.mode != "none":
        offsets = ", ".join(f"{a} = {number(o)}" for a, o in f.offsets.items())
        mode = {"leader": f"leader {f.leader}", "reference": "reference",
                "consensus": f"consensus gain {number(f.gain)}"}[f.mode]
        out.append("coordinate paths " + (f"offsets {offsets} " if offsets else "") + mode)
    out += [f"option {k} = {v.replace('-', '_') if isinstance(v, str) else number(v)}"
            for k, v in m.options.items()]
    return "\n".join(out) + "\n"
