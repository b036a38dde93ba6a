"""The canonical text of a mission (``stlplan fmt``): one statement per line, in a
fixed order, with names made explicit. It loads back to an equal Mission."""

from __future__ import annotations

import math

from stlplan.logic.printer import number, to_text
from stlplan.mission.geometry import Region, Shape
from stlplan.mission.model import Agent, Bound, Mission, Network


def shape_text(s: Shape) -> str:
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


def _bound(b: Bound) -> str:
    expr = ""
    for k, (c, name) in enumerate(b.terms):
        mag = "" if abs(c) == 1 else f"{number(abs(c))} * "
        sign = ("-" if c < 0 else "") if k == 0 else (" - " if c < 0 else " + ")
        expr += f"{sign}{mag}{name}"
    if math.isinf(b.lo):
        return f"{expr} <= {number(b.hi)}"
    if math.isinf(b.hi):
        return f"{expr} >= {number(b.lo)}"
    return f"{number(b.lo)} <= {expr} <= {number(b.hi)}"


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
        lines.append("  input " + ", ".join(_bound(b) for b in a.input_bounds))
    if a.state_bounds:
        lines.append("  state " + ", ".join(_bound(b) for b in a.state_bounds))
    if a.size:
        lines.append(f"  size {number(a.size)}")
    return lines + ["}"]


def _network(net: Network) -> list[str]:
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
    c = net.coordination
    arrival = "simultaneous" if c.arrival == "simultaneous" else f"every {number(c.interval)}"
    lead = "" if c.leader is None else f" leader {c.leader} pace {number(c.pace)}"
    return lines + ["}", f"coordinate arrival {arrival}{lead}"]


def mission_text(m: Mission) -> str:
    out = [f"mission {m.name}", f"dialect {m.dialect.value}",
           f"time step {number(m.dt)} horizon {number(m.horizon)}", "",
           f"workspace {shape_text(m.workspace)}"]
    out += [_region(r) for r in m.regions.values()]
    out.append("")
    for a in m.agents:
        out += _agent(a)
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
        out += _network(m.network)
    out += [f"option {k} = {v if isinstance(v, str) else number(v)}" for k, v in m.options.items()]
    return "\n".join(out) + "\n"
