"""Export a formula's network of timed automata as a UPPAAL model (XML, flat-1_2 DTD).

Its reachability query holds exactly when the formula is satisfiable.

UPPAAL is dense-time and interleaving; stlplan's network is discrete-time and
lock-step (one edge per component per step, ``stlplan.automata.timed``). The export
makes UPPAAL run the lock-step product exactly, with no clock variables at all:

- **Time** is the bounded integer ``t`` (the step index k, sample k at time k*dt;
  interval bounds are already in steps of dt), and each component's clock is a
  bounded integer in its template, capped at its largest constant + 1 as in
  ``timed`` (a cap changes no comparison, so the language is the uncapped one).
  UPPAAL's delays change nothing in this model.
- **A step** is a round of turns, serialised by the global ``turn``: at turn 0 the
  template ``Env`` sets every proposition (``bool p_<name>``), one nondeterministic
  choice per proposition; at turn i the i-th component takes exactly one edge; at
  turn n + 1 ``Env`` ends the step (``t = t + 1``). Only the process whose turn it is
  has an enabled edge, so the interleavings UPPAAL explores are exactly the choices
  of valuations and of edges.
- **An edge** of a component reads its clock at the step it is taken (guard), the
  propositions of that step (its label), and its request flag ``req_<name>``, which
  the parent (earlier in the turn order) raised at this step or not; it lowers its
  own flag, raises its children's, and sets its clock to its value at the next step:
  1 if it resets it, else one more (capped). A location's invariant must hold at
  every step spent in it: it is checked at entry, as a guard on the next step's
  values (``x + 1``, ``t + 1``), and shown as the location's comment.
- **The query** ``E<> (t == H + 1 && turn == 0 && every component accepting)`` asks
  for a run that has read steps 0..H, the H + 1 samples of a trace, and ends with
  nothing pending: it holds iff some trace of H + 1 samples satisfies the formula at
  step 0 (robustness > 0, propositions as 0/1 signals), unbounded operators meaning
  "within the horizon" as in ``stlplan.logic.robustness``. H must cover the formula's
  horizon (``stlplan automaton`` refuses less). Region atoms (``in(A)``) are free
  propositions here: the geometry that relates them is the grid's, not this model's.

tests/automata/test_uppaal_semantics.py checks this with an interpreter of the XML
written independently of this module: the query against brute-force satisfiability
by the monitor on hundreds of random formulas, and runs on one trace against the
monitor's verdict on every short trace.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable

from stlplan.automata.timed import (GLOBAL, ClockConstraint, Edge, Lit, LitAtom, Network,
                                    TimedAutomaton)

DOCTYPE = ("<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.1//EN' "
           "'http://www.it.uu.se/research/group/darts/uppaal/flat-1_2.dtd'>")

#: UPPAAL's reserved keywords (docs.uppaal.org, "Reserved Keywords")
RESERVED = frozenset(
    "chan clock double bool int commit const urgent broadcast init process state invariant "
    "location guard sync assign system trans deadlock and or not imply true false for forall "
    "exists while do if else return typedef struct rate before_update after_update meta "
    "priority progress scalar select void default string minE maxE Pr switch case continue "
    "break enum".split())
TURN, ENV = "turn", "Env"


def _ident(text: str) -> str:
    """Make a UPPAAL identifier of ``text``: non-word runs become ``_``.

    A reserved word or a leading digit gets an underscore.
    """
    s = re.sub(r"\W+", "_", text).strip("_") or "_"
    return f"_{s}" if s[0].isdigit() else f"{s}_" if s in RESERVED else s


def _prop_names(network: Network) -> dict[LitAtom, str]:
    """Name one ``bool`` per atom used by an edge label: ``p_<atom>``.

    ``in(robot, A)`` -> ``p_in_robot_A``, numbered when two atoms would print alike.
    """
    atoms = sorted({lit.atom for c in network.components for e in c.edges for lit in e.label},
                   key=lambda a: str(Lit(a)))
    out: dict[LitAtom, str] = {}
    for a in atoms:
        name = "p_" + re.sub(r"\W+", "_", str(Lit(a))).strip("_")
        while name in out.values():
            name += "_"
        out[a] = name
    return out


def _constraint(c: ClockConstraint, clock: str) -> str:
    """``c`` over the expression ``clock`` (a variable, or its next-step value)."""
    bound = (f"H - {c.bound}" if c.bound else "H") if c.horizon else str(c.bound)
    return f"{clock} {c.op} {bound}"


def _next(e: Edge, clock: str) -> str:
    """Return the value of ``clock`` at the step after ``e`` is taken."""
    if clock == GLOBAL:
        return f"{GLOBAL} + 1"
    return "1" if clock in e.resets else f"{clock} + 1"


def _label(parent: ET.Element, kind: str, parts: Iterable[str], sep: str) -> None:
    parts = list(parts)
    if parts:
        ET.SubElement(parent, "label", kind=kind).text = sep.join(parts)


def _env(nta: ET.Element, props: list[str], n: int) -> None:
    """Build the environment template: the propositions' choices, then the end of the step.

    At turn 0 one choice per proposition, then turn 1; at turn n + 1 the end of the step.
    """
    tpl = ET.SubElement(nta, "template")
    ET.SubElement(tpl, "name").text = ENV
    ET.SubElement(tpl, "declaration").text = (
        "// chooses the propositions of step t (turn 0), ends the step (turn n + 1)")
    locs = [f"choose_{j}" for j in range(max(1, len(props)))]
    for loc in locs:
        ET.SubElement(ET.SubElement(tpl, "location", id=f"{ENV}_{loc}"), "name").text = loc
    ET.SubElement(tpl, "init", ref=f"{ENV}_{locs[0]}")

    def edge(src: str, dst: str, guard: list[str], assign: list[str]) -> None:
        tr = ET.SubElement(tpl, "transition")
        ET.SubElement(tr, "source", ref=f"{ENV}_{src}")
        ET.SubElement(tr, "target", ref=f"{ENV}_{dst}")
        _label(tr, "guard", guard, " && ")
        _label(tr, "assignment", assign, ", ")

    start = [f"{TURN} == 0", f"{GLOBAL} <= H"]
    if not props:
        edge(locs[0], locs[0], start, [f"{TURN} = 1"])
    for j, p in enumerate(props):
        last = j == len(props) - 1
        for value in ("true", "false"):
            edge(locs[j], locs[0] if last else locs[j + 1], start if j == 0 else [],
                 [f"{p} = {value}"] + ([f"{TURN} = 1"] if last else []))
    edge(locs[0], locs[0], [f"{TURN} == {n + 1}"], [f"{GLOBAL} = {GLOBAL} + 1", f"{TURN} = 0"])


def _component(nta: ET.Element, comp: TimedAutomaton, turn: int, props: dict[LitAtom, str],
               locname: dict[str, str]) -> None:
    tpl = ET.SubElement(nta, "template")
    ET.SubElement(tpl, "name").text = comp.name
    caps = comp.caps()
    ET.SubElement(tpl, "declaration").text = (
        f"// {comp.formula}\n// moves at turn {turn}\n"
        + "".join(f"int[0,{caps[x]}] {x} = 0;  // clock, capped at {caps[x]}\n"
                  for x in comp.clocks))
    ids = {loc: f"{comp.name}_{i}" for i, loc in enumerate(comp.locations)}
    for loc in comp.locations:
        el = ET.SubElement(tpl, "location", id=ids[loc])
        ET.SubElement(el, "name").text = locname[loc]
        inv = comp.invariants.get(loc)
        if inv:
            ET.SubElement(el, "label", kind="comments").text = (
                "invariant " + " && ".join(_constraint(c, c.clock) for c in inv)
                + ", checked by the guards of the edges into it on the next step's values")
    ET.SubElement(tpl, "init", ref=ids[comp.initial])
    req = f"req_{comp.name}"
    for e in comp.edges:
        tr = ET.SubElement(tpl, "transition")
        ET.SubElement(tr, "source", ref=ids[e.source])
        ET.SubElement(tr, "target", ref=ids[e.target])
        guard = [f"{TURN} == {turn}"] + [_constraint(c, c.clock) for c in e.guard]
        guard += [props[lit.atom] if lit.positive else f"!{props[lit.atom]}"
                  for lit in sorted(e.label, key=str)]
        if e.request is not None:
            guard.append(req if e.request else f"!{req}")
        guard += [_constraint(c, _next(e, c.clock))
                  for c in comp.invariants.get(e.target, ())]
        assign = [f"{x} = 1" if x in e.resets else f"{x} = ({x} < {caps[x]} ? {x} + 1 : {caps[x]})"
                  for x in comp.clocks]
        assign += [f"{req} = false"] if turn > 1 else []     # the root has no parent
        assign += [f"req_{c} = true" for c in sorted(e.emits)] + [f"{TURN} = {turn + 1}"]
        _label(tr, "guard", guard, " && ")
        _label(tr, "assignment", assign, ", ")


def to_uppaal(network: Network, horizon: int, dt: float = 1.0) -> str:
    """Export the network as UPPAAL XML text for traces of ``horizon`` + 1 samples.

    See the module docstring for the semantics (discrete time, no clocks).

    Parameters
    ----------
    network : Network
        The network (``translate``).
    horizon : int
        H, in steps of ``dt``.
    dt : float, default 1.0
        The step the network was translated with (the file's comments state it).

    Returns
    -------
    str
        The XML text, whose query ``E<> ...`` holds iff some trace of H + 1 samples
        satisfies the formula.
    """
    comps = network.components
    props = _prop_names(network)
    names = list(props.values())
    n = len(comps)
    locname = {loc: _ident(loc) for c in comps for loc in c.locations}
    nta = ET.Element("nta")
    decl = [f"// stlplan: {network.formula}",
            f"// Discrete time: step k is sample k, at time k*dt with dt = {dt:g}; interval",
            "// bounds are in steps of dt.",
            "// One step: Env sets the propositions (turn 0), each component takes exactly",
            f"// one edge (turns 1..{n}, parents first: requests flow down within the step),",
            f"// Env ends the step (turn {n + 1}: t = t + 1). Component clocks are bounded",
            "// integers: an edge reads the value of its step and sets the next step's (1 after",
            "// a reset, else one more, capped above every constant compared with it).",
            "// Query: E<> (t == H + 1 && turn == 0 && all accepting) holds iff some trace of",
            "// H + 1 samples (steps 0..H) satisfies the formula at step 0 (robustness > 0,",
            "// propositions as 0/1 signals; unbounded operators: within the horizon).",
            "// Region atoms in(A) are free propositions: no geometry relates them here.",
            f"const int H = {horizon};",
            f"int[0,{horizon + 1}] {GLOBAL} = 0;  // the step",
            f"int[0,{n + 1}] {TURN} = 0;  // who moves in the step"]
    decl += [f"bool {p};  // {Lit(a)}" for a, p in props.items()]
    decl += [f"bool req_{c.name};  // {c.name} requested at this step" for c in comps[1:]]
    ET.SubElement(nta, "declaration").text = "\n".join(decl)
    _env(nta, names, n)
    for i, comp in enumerate(comps):
        _component(nta, comp, i + 1, props, locname)
    procs = [ENV] + [c.name for c in comps]
    ET.SubElement(nta, "system").text = (
        "".join(f"P_{p} = {p}();\n" for p in procs)
        + "system " + ", ".join(f"P_{p}" for p in procs) + ";")
    q = ET.SubElement(ET.SubElement(nta, "queries"), "query")
    accept = [f"{GLOBAL} == H + 1", f"{TURN} == 0"] + [
        "(" + " || ".join(f"P_{c.name}.{locname[loc]}" for loc in sorted(c.accepting)) + ")"
        for c in comps]
    ET.SubElement(q, "formula").text = "E<> (" + " && ".join(accept) + ")"
    ET.SubElement(q, "comment").text = (
        f"satisfiable: some trace of H + 1 = {horizon + 1} samples satisfies {network.formula}")
    ET.indent(nta)
    return ("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n" + DOCTYPE + "\n"
            + ET.tostring(nta, encoding="unicode") + "\n")
