"""The Plan's JSON round trip, and the public ``stlplan.plan`` staying a function."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

import stlplan
from stlplan.errors import StlplanError
from stlplan.results import Plan

SPECS = Path(__file__).resolve().parent.parent / "specs"


def test_plan_json_round_trip_and_api_name_survives_submodule_import():
    m = stlplan.load_mission(SPECS / "reach_avoid.stl")
    p = stlplan.plan(m)
    importlib.import_module("stlplan.results")  # must not shadow the function
    assert callable(stlplan.plan)
    q = Plan.from_json(p.to_json())
    assert q.report == p.report and q.status == p.status and q.robustness == p.robustness
    for a, b in zip(p.trajectories, q.trajectories, strict=True):
        assert a.state_names == b.state_names and a.input_names == b.input_names
        assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)


@pytest.mark.parametrize("text, match", [("{", "1:2: not JSON"), ("[]", "not a stlplan plan"),
                                         ('{"schema": "stlplan.plan/1"}', "malformed plan")])
def test_malformed_plan_files_are_named(text, match):
    with pytest.raises(StlplanError, match=match):
        Plan.from_json(text, "p.json")
