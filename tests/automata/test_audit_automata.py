"""Audit (h3) of `stlplan automaton` and the automata backend's option handling.

Regressions for defects found by the audit: a UPPAAL horizon beyond 32-bit integers
written silently, and options the automata backend does not use (``--gap 0``,
``--no-intersample``) accepted without a word.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from stlplan.backends import plan
from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission
from tests.conftest import REPO


@pytest.mark.parametrize("horizon", ["1e300", "1e12", "2147483648"])
def test_a_uppaal_horizon_beyond_the_step_limit_is_refused(tmp_path, capsys, horizon):
    """UPPAAL's integers are 32-bit and ``t`` ranges over 0..H + 1: a horizon of more
    than 1e9 steps was written as a 300-digit ``const int H``; it is bad input."""
    out = tmp_path / "m.xml"
    code = main(["automaton", "--formula", "F[0,2] p", "--uppaal", str(out),
                 "--horizon", horizon])
    err = capsys.readouterr().err
    assert code == 2 and "--horizon" in err and "1e+09 time steps" in err
    assert not out.exists()


def test_a_uppaal_horizon_at_the_limit_still_fits_32_bit_integers(tmp_path, capsys):
    out = tmp_path / "m.xml"
    assert main(["automaton", "--formula", "F[0,2] p", "--uppaal", str(out),
                 "--horizon", "1e9"]) == 0
    capsys.readouterr()
    decl = ET.fromstring(out.read_text().split("\n", 2)[2]).find("declaration").text
    bounds = [int(w.split(",")[1].rstrip("]")) for w in decl.split() if w.startswith("int[")]
    assert max(bounds) <= 2**31 - 1


def test_a_mission_horizon_over_a_tiny_dt_is_refused_by_name(tmp_path, capsys):
    """``--dt`` overrides the mission's step: its horizon then counts too many steps."""
    spec = tmp_path / "m.stl"
    spec.write_text("mission m\ndialect MITL\ntime step 1 horizon 40\n"
                    "workspace box(0, 4, 0, 4)\nregion A = box(0, 1, 0, 1)\n"
                    "agent r : unicycle { start (0.5, 0.5) }\nrequire F[0,1] A\n")
    code = main(["automaton", str(spec), "--dt", "1e-8", "--uppaal", str(tmp_path / "o.xml")])
    err = capsys.readouterr().err
    assert code == 2 and "the mission's horizon" in err
    assert not (tmp_path / "o.xml").exists()


@pytest.mark.parametrize("option,flag", [({"gap": 0.0}, "--gap"),
                                         ({"intersample": False}, "--no-intersample"),
                                         ({"margin": 0.5}, "--margin")])
def test_options_the_automata_backend_does_not_use_are_refused(option, flag):
    """``--gap 0`` (0 == False) and ``--no-intersample`` (False) were taken for "not
    given" and silently dropped; every option the backend does not use is refused."""
    m = load_mission(REPO / "specs" / "rooms.stl")
    with pytest.raises(StlplanError, match=f"{flag} is not an option of the automata"):
        plan(m, "automata", **option)


def test_cli_refuses_gap_zero_for_the_automata_backend(capsys):
    code = main(["plan", str(REPO / "specs" / "rooms.stl"), "--gap", "0", "--quiet"])
    assert code == 2 and "--gap is not an option of the automata" in capsys.readouterr().err
