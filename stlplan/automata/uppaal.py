"""Export a network of timed automata in UPPAAL's XML format (flat-1_2 DTD).

One template per component with its own clock, locations with invariants, the
initial location, and one transition per edge: the guard conjoins the clock
constraints with the edge's literals (global ``bool`` variables, one per
proposition) and its request condition (``req_<name>``), the assignment resets the
clocks and raises the requests it emits. The global clock ``t`` and the horizon
``const int H`` are declared once. The query ``E<> ...`` asks for a state with every
component in an accepting location.

UPPAAL's semantics are dense-time and interleaving, while stlplan's product is
discrete-time and lock-step (one edge per component per step, see
``stlplan.automata.timed``); the export is for inspecting and simulating the
construction in UPPAAL, not a proof obligation it can discharge as is.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from stlplan.automata.timed import GLOBAL, Lit, Network

DOCTYPE = ("<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.1//EN' "
           "'http://www.it.uu.se/research/group/darts/uppaal/flat-1_2.dtd'>")


def _ident(text: str) -> str:
    s = re.sub(r"\W+", "_", text).strip("_")
    return s if s and not s[0].isdigit() else f"p_{s}"


def prop_name(lit: Lit) -> str:
    """The UPPAAL variable of a literal's proposition (``in(robot, A)`` -> ``in_robot_A``)."""
    return _ident(str(Lit(lit.atom, True)))


def to_uppaal(network: Network, horizon: int) -> str:
    """The network as UPPAAL XML text; ``horizon`` is H in steps."""
    props = sorted({prop_name(lit) for c in network.components for e in c.edges
                    for lit in e.label})
    reqs = [f"req_{c.name}" for c in network.components[1:]]
    nta = ET.Element("nta")
    decl = [f"// {network.formula}", f"clock {GLOBAL};", f"const int H = {horizon};"]
    decl += [f"bool {p};" for p in props] + [f"bool {r};" for r in reqs]
    ET.SubElement(nta, "declaration").text = "\n".join(decl)
    for comp in network.components:
        tpl = ET.SubElement(nta, "template")
        ET.SubElement(tpl, "name").text = comp.name
        ET.SubElement(tpl, "declaration").text = (
            f"// {comp.formula}\n" + "".join(f"clock {x};\n" for x in comp.clocks))
        ids = {loc: f"{comp.name}_{i}" for i, loc in enumerate(comp.locations)}
        for loc in comp.locations:
            el = ET.SubElement(tpl, "location", id=ids[loc])
            ET.SubElement(el, "name").text = loc
            inv = comp.invariants.get(loc)
            if inv:
                ET.SubElement(el, "label", kind="invariant").text = " && ".join(map(str, inv))
        ET.SubElement(tpl, "init", ref=ids[comp.initial])
        for e in comp.edges:
            tr = ET.SubElement(tpl, "transition")
            ET.SubElement(tr, "source", ref=ids[e.source])
            ET.SubElement(tr, "target", ref=ids[e.target])
            guard = [str(c).replace("H-", "H - ") for c in e.guard]
            guard += [prop_name(lit) if lit.positive else f"!{prop_name(lit)}"
                      for lit in sorted(e.label, key=str)]
            if e.request is not None:
                guard.append(("" if e.request else "!") + f"req_{comp.name}")
            if guard:
                ET.SubElement(tr, "label", kind="guard").text = " && ".join(guard)
            assign = [f"{x} = 0" for x in sorted(e.resets)]
            assign += [f"req_{c} = true" for c in sorted(e.emits)]
            if assign:
                ET.SubElement(tr, "label", kind="assignment").text = ", ".join(assign)
    names = [c.name for c in network.components]
    procs = ", ".join(f"P_{n}" for n in names)
    ET.SubElement(nta, "system").text = (
        "".join(f"P_{n} = {n}();\n" for n in names) + f"system {procs};")
    queries = ET.SubElement(nta, "queries")
    q = ET.SubElement(queries, "query")
    accept = " && ".join(
        "(" + " || ".join(f"P_{c.name}.{loc}" for loc in sorted(c.accepting)) + ")"
        for c in network.components)
    ET.SubElement(q, "formula").text = f"E<> ({accept})"
    ET.SubElement(q, "comment").text = "acceptance: every component in an accepting location"
    ET.indent(nta)
    return ("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n" + DOCTYPE + "\n"
            + ET.tostring(nta, encoding="unicode") + "\n")
