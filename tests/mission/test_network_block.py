"""The mission language's `network` block and `coordinate` statement: what they
parse to, that `stlplan fmt` round-trips them, and that bad input is located.
(Every file in specs/invalid/ is also run through the CLI by test_invalid_specs.py.)"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from stlplan.errors import SpecError, SpecSyntaxError
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.mission.model import Coordination, Network
from stlplan.mission.printer import mission_text

REPO = Path(__file__).resolve().parents[2]
HEAD = """mission n
time step 0.5 horizon 10
workspace box(0, 10, 0, 10)
agent a : single_integrator { start (1, 1) }
agent b : single_integrator { start (3, 1) }
agent c : single_integrator { start (5, 1) }
require G dist(a, b) >= 0.1
"""


def load(tail: str):
    return loads_mission(HEAD + tail, "n.stl")


def test_a_mission_without_network_has_none():
    assert load("").network is None


def test_full_block_parses_to_the_network():
    m = load("""network undirected {
  edges a - b
  switch every 2 among {b - c}, {a - c}, {}
  dropout 0.2 seed 7
  window 6
}
coordinate arrival every 2.5 leader b pace 0.8
""")
    assert m.network == Network(
        directed=False, edges=(("a", "b"),),
        schedule=((0.0, (("b", "c"),)), (2.0, (("a", "c"),)), (4.0, ())), every=2.0,
        dropout=0.2, seed=7, window=6.0,
        coordination=Coordination("intervals", 2.5, "b", 0.8))


def test_directed_edges_and_explicit_switch_times():
    m = load("network directed {\n edges a -> b\n switch at 0 {b -> c}, 3.5 {c -> a, a -> c}\n}\n")
    net = m.network
    assert net.directed and net.edges == (("a", "b"),) and net.every is None
    assert net.schedule == ((0.0, (("b", "c"),)), (3.5, (("c", "a"), ("a", "c"))))
    assert net.coordination == Coordination()          # simultaneous by default


@pytest.mark.parametrize("spec", sorted((REPO / "specs").glob("coop_*.stl")),
                         ids=lambda p: p.stem)
def test_fmt_round_trips_the_cooperative_specs(spec):
    m = load_mission(spec)
    assert m.network is not None
    again = loads_mission(mission_text(m), "canonical.stl")
    assert replace(again, source=None) == replace(m, source=None)


@pytest.mark.parametrize("tail", [
    "network directed {\n edges a -> b, b -> c\n switch at 0 {c -> a}, 2 {}\n}\n",
    "network undirected {\n switch every 0.5 among {a - b}, {b - c}\n dropout 0 seed 3\n}\n"
    "coordinate arrival simultaneous leader a pace 1.5\n",
    "network undirected {\n}\n",
])
def test_fmt_round_trips_every_form(tail):
    m = load(tail)
    again = loads_mission(mission_text(m), "canonical.stl")
    assert again.network == m.network


def test_network_words_still_name_regions_in_formulas():
    """The new keywords are contextual: `edges`, `window`, `every` still name regions."""
    m = loads_mission(HEAD.replace("require G dist(a, b) >= 0.1\n", "") +
                      "region edges = box(1, 2, 1, 2)\nregion window = box(3, 4, 3, 4)\n"
                      "require F in(a, edges) & F in(b, window)\n"
                      "network undirected {\n edges a - b, b - c\n}\n", "n.stl")
    assert set(m.regions) == {"edges", "window"} and m.network.edges == (("a", "b"), ("b", "c"))


@pytest.mark.parametrize("tail, message, line", [
    ("network undirected {\n edges a - z\n}\n", "undefined agent 'z' in the network", 9),
    ("network undirected {\n dropout -0.1\n}\n", "drop-out probability is in [0, 1]", 9),
    ("network undirected {\n switch at 1 {a - b}, 1 {b - c}\n}\n",
     "switch times must be increasing: 1 comes after 1", 9),
    ("network undirected {\n switch at 0.25 {a - b}\n}\n",
     "the switch time 0.25 is not a multiple of the time step dt = 0.5", 9),
    ("network undirected {\n switch every 5 among {a - b}, {b - c}, {a - c}\n}\n",
     "topology 3 would start at 10, not within the horizon 10", 9),
    ("network undirected {\n window 12\n}\n", "connectivity window T must be in (0, 10]", 9),
    ("network directed {\n edges a - b\n}\n", "a directed network's edges are written a -> b", 9),
    ("network undirected {\n dropout 0.1\n dropout 0.2\n}\n", "a second `dropout`", 10),
    ("network undirected {\n edges a - b\n}\ncoordinate arrival every 0\n",
     "arrivals are separated by a positive interval", 11),
    ("network undirected {\n edges a - b\n}\ncoordinate arrival simultaneous leader a pace 0\n",
     "the leader's pace is a positive rate", 11),
])
def test_bad_network_input_is_a_located_spec_error(tail, message, line):
    with pytest.raises(SpecError) as info:
        load(tail)
    assert message in info.value.message
    assert info.value.loc is not None and info.value.loc.line == line


def test_syntax_error_inside_the_block():
    with pytest.raises(SpecSyntaxError) as info:
        load("network undirected {\n edges a = b\n}\n")
    assert info.value.loc.line == 9
