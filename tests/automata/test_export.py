"""UPPAAL XML and Graphviz exports, and the `stlplan automaton` command."""

from __future__ import annotations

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
    assert "clock t;" in decl and "const int H = 12;" in decl
    assert "bool a;" in decl and "bool b;" in decl
    templates = root.findall("template")
    assert [t.find("name").text for t in templates] == [c.name for c in net.components]
    for tpl, comp in zip(templates, net.components, strict=True):
        assert len(tpl.findall("location")) == len(comp.locations)
        assert len(tpl.findall("transition")) == len(comp.edges)
        ids = {loc.get("id") for loc in tpl.findall("location")}
        assert tpl.find("init").get("ref") in ids
        for tr in tpl.findall("transition"):
            assert tr.find("source").get("ref") in ids and tr.find("target").get("ref") in ids
        for x in comp.clocks:
            assert f"clock {x};" in tpl.find("declaration").text
    f1 = templates[1]
    invs = [lab.text for lab in f1.iter("label") if lab.get("kind") == "invariant"]
    assert invs == ["x <= 4"]
    guards = [lab.text for lab in f1.iter("label") if lab.get("kind") == "guard"]
    assert any("x >= 2" in g and "x <= 4" in g and "a" in g for g in guards)
    assigns = [lab.text for lab in f1.iter("label") if lab.get("kind") == "assignment"]
    assert "x = 0" in assigns
    system = root.find("system").text
    assert "system P_phi, P_F1, P_U2;" in system
    query = root.find("queries/query/formula").text
    assert query.startswith("E<> (") and "P_F1.idle" in query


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


def test_automaton_command_bad_input_exits_2(capsys):
    assert main(["automaton", "--formula", "F[0,2 a"]) == 2
    assert main(["automaton", "--formula", "F[1,1] a"]) == 2      # punctual: not MITL
    assert main(["automaton", "--formula", "G F[1,2] a"]) == 2    # not translated
    err = capsys.readouterr().err
    assert "Traceback" not in err
