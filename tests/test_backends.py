"""The planner registry and the plan stage's options (issue 20): every backend list
comes from ``PLANNERS``; an option the chosen backend does not use is an error, not
silently dropped; the caller's option wins over the mission's ``option``."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest

from stlplan.backends import PLANNERS, PlanOptions, plan
from stlplan.cli import build_parser, main
from stlplan.errors import StlplanError
from stlplan.mission.loader import OPTIONS, load_mission, loads_mission

SPECS = Path(__file__).resolve().parent.parent / "specs"


def test_every_backend_list_is_the_registry():
    assert set(PLANNERS) == {"milp", "automata", "bernstein"}
    assert set(OPTIONS["backend"]) == set(PLANNERS)
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for command in ("plan", "run", "coordinate"):
        backend = next(a for a in sub.choices[command]._actions if a.dest == "backend")
        assert list(backend.choices) == list(PLANNERS), command


def test_each_backend_names_only_real_options():
    names = {f.name for f in fields(PlanOptions)}
    for p in PLANNERS.values():
        assert p.options <= names, p.name


def test_an_option_the_backend_does_not_use_is_an_error(tmp_path, capsys):
    """The issue's case: automata with MILP options exited 0 and wrote nothing."""
    m = load_mission(SPECS / "rooms.stl")
    with pytest.raises(StlplanError, match="--gap, --solver, --solver-seed are not options of the "
                                           "automata backend"):
        plan(m, "automata", solver="highs", gap=0.5, solver_seed=3)
    model = tmp_path / "m.mps"
    assert main(["plan", str(SPECS / "rooms.stl"), "--backend", "automata", "--solver",
                 "highs", "--gap", "0.5", "--solver-seed", "3", "--write-model", str(model)]) == 2
    assert "--write-model" in capsys.readouterr().err
    assert not model.exists()
    with pytest.raises(StlplanError, match="--cell is not an option of the milp backend"):
        plan(m, "milp", cell=0.5)


def test_unknown_backend_lists_the_registry():
    m = load_mission(SPECS / "rooms.stl")
    with pytest.raises(StlplanError, match="expected one of: milp, automata, bernstein"):
        plan(m, "gcs")


MISSION = """mission opts
time step 1 horizon 12
workspace box(0, 10, 0, 10)
region goal = box(6, 8, 6, 8)
agent r : single_integrator { start (1, 1) input |vx| <= 2, |vy| <= 2 }
require F in(goal)
option backend = automata
option cell = 1
"""


def test_the_callers_option_wins_over_the_missions():
    m = loads_mission(MISSION, "opts.stl")
    assert plan(m).backend == "automata"            # the mission's option backend
    assert plan(m, "milp").backend == "milp"        # the caller's backend wins
    coarse = plan(m, cell=2.0)                      # the caller's cell wins over option cell
    fine = plan(m)
    assert fine.satisfied and coarse.satisfied
    assert fine.stats["grid_cells"] == 4 * coarse.stats["grid_cells"] == 100
