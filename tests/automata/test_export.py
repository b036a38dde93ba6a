"""UPPAAL XML and Graphviz exports, and the `stlplan automaton` command."""

from __future__ import annotations

import re
from pathlib import Path
import xml.etree.ElementTree as ET

from stlplan.automata.dot import to_dot
from stlplan.automata.mitl import translate
from stlplan.automata.uppaal import to_uppaal
from stlplan.cli import main
from stlplan.logic.parser import parse_formula


def test_uppaal_xml_parses_back_with_the_network_structure():
    net = translate(parse_formula("F[2,4] a & (!a U[0,3] b)", "MITL"))
    root = ET.fromstring(to_uppaal(net, 12).split("\n", 2)[2])
    assert root.tag == "nta"
    decl = root.find("declaration").text
    assert "const int H = 12;" in decl and "int[0,13] t = 0;" in decl
    assert f"int[0,{len(net.components) + 1}] turn = 0;" in decl
    assert "bool p_a;" in decl and "bool p_b;" in decl
    assert not re.search(r"^\s*clock\b", decl, re.M)        # discrete time: no clocks
    templates = root.findall("template")
    assert [t.find("name").text for t in templates] == ["Env"] + [c.name for c in net.components]
    for tpl, comp in zip(templates[1:], net.components, strict=True):
        assert len(tpl.findall("location")) == len(comp.locations)
        assert len(tpl.findall("transition")) == len(comp.edges)
        ids = {loc.get("id") for loc in tpl.findall("location")}
        assert tpl.find("init").get("ref") in ids
        for tr in tpl.findall("transition"):
            assert tr.find("source").get("ref") in ids and tr.find("target").get("ref") in ids
        for x, cap in comp.caps().items():
            assert f"int[0,{cap}] {x} = 0;" in tpl.find("declaration").text
    names = [loc.find("name").text for t in templates for loc in t.findall("location")]
    assert "init" not in names and "init_" in names          # a UPPAAL keyword
    f1 = templates[2]
    comments = [lab.text for lab in f1.iter("label") if lab.get("kind") == "comments"]
    assert comments and comments[0].startswith("invariant x <= 4")
    guards = [lab.text for lab in f1.iter("label") if lab.get("kind") == "guard"]
    assert all(g.startswith("turn == 2") for g in guards)
    assert any("x >= 2" in g and "x <= 4" in g and "p_a" in g for g in guards)
    assigns = [lab.text for lab in f1.iter("label") if lab.get("kind") == "assignment"]
    assert any(a.startswith("x = 1, req_F1 = false") for a in assigns)
    system = root.find("system").text
    assert "system P_Env, P_phi, P_F1, P_U2;" in system
    query = root.find("queries/query/formula").text
    assert query.startswith("E<> (t == H + 1 && turn == 0 && (P_phi.run)")
    assert "(P_F1.idle)" in query


def test_dot_has_one_cluster_per_component():
    net = translate(parse_formula("G F[0,2] a", "MITL"))
    text = to_dot(net)
    assert text.startswith("digraph network {") and text.rstrip().endswith("}")
    assert text.count("subgraph") == len(net.components)
    assert text.count(" -> ") == net.edges + len(net.components)
    assert "doublecircle" in text


def test_automaton_command_prints_and_exports(tmp_path, capsys):
    xml, dot = tmp_path / "x.xml", tmp_path / "x.dot"
    rc = main(["automaton", "--formula", "F[0,4] a & F[0,4] b", "--uppaal", str(xml),
               "--dot", str(dot), "--stats"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "3 components, 6 locations, 2 clocks" in out
    assert "stats      edges = 12" in out and "translation_seconds" in out
    ET.fromstring(xml.read_text().split("\n", 2)[2])
    assert dot.read_text().startswith("digraph")


def test_uppaal_horizon_shorter_than_the_formula_is_refused(tmp_path, capsys):
    """Traces of H + 1 samples that do not cover the formula's horizon cannot decide it."""
    xml = tmp_path / "x.xml"
    assert main(["automaton", "--formula", "F[0,5] p", "--horizon", "4",
                 "--uppaal", str(xml)]) == 2
    err = capsys.readouterr().err
    assert "--horizon 4 is shorter than the formula's horizon, 5 (5 steps" in err
    assert not xml.exists()
    assert main(["automaton", "--formula", "F[0,5] p", "--horizon", "5",
                 "--uppaal", str(xml)]) == 0 and xml.exists()


def test_automaton_command_bad_input_exits_2(capsys):
    assert main(["automaton", "--formula", "F[0,2 a"]) == 2
    assert main(["automaton", "--formula", "F[1,1] a"]) == 2      # punctual: not MITL
    assert main(["automaton", "--formula", "G F[1,2] a"]) == 2    # not translated
    err = capsys.readouterr().err
    assert "Traceback" not in err


def test_automaton_horizon_is_in_time_units(tmp_path, capsys):
    """--horizon is a time, like every other time option (issue 20): with dt 0.5 a
    horizon of 2 is 4 steps; a horizon that is not a multiple of dt is refused."""
    xml = tmp_path / "x.xml"
    assert main(["automaton", "--formula", "F[0,2] p", "--dt", "0.5", "--horizon", "2",
                 "--uppaal", str(xml), "--stats"]) == 0
    assert "stats      horizon = 2 (4 steps)" in capsys.readouterr().out
    assert main(["automaton", "--formula", "F[0,2] p", "--dt", "0.5", "--horizon", "1.2"]) == 2
    assert "not a multiple of the time step 0.5" in capsys.readouterr().err


def test_automaton_from_a_mission_file(capsys):
    """The mission's formula (over its regions), time step and horizon."""
    spec = Path(__file__).resolve().parents[2] / "specs" / "rooms.stl"
    assert main(["automaton", str(spec), "--stats"]) == 0
    out = capsys.readouterr().out
    assert "in(" in out and "stats      horizon = " in out
    assert main(["automaton", str(spec), "--formula", "F p"]) == 2
    assert "exactly one" in capsys.readouterr().err


def test_dot_labels_break_lines_instead_of_printing_backslash_n():
    from stlplan.automata.dot import to_dot
    text = to_dot(translate(parse_formula("F[1,3] p", "MITL"), 1.0))
    assert "\\\\n" not in text and "\\n" in text
