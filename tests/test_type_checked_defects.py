"""What the type checker (mypy, issue 20) found in code that ran: two defects (their
tests fail on the code before the fix) and a None case now narrowed explicitly (its test
pins the answer it gave before)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stlplan.cli import _num
from stlplan.control.controllers import make_controller
from stlplan.control.plants import make_plant
from stlplan.control.reference import Reference
from stlplan.control.track import initial_state, simulate
from stlplan.control.triggers import parse_trigger
from tests.control.test_triggers import H, di_plan


def test_simulate_needs_the_initial_state():
    """``x0`` defaulted to None, which numpy broadcast into NaN states: ``simulate``
    returned runs of NaN without a word. It is a required keyword now; given, the runs
    start at it."""
    plan = di_plan(np.array([[0.2, 0.1], [-0.1, 0.2]]))
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    ref = Reference.from_trajectories(plan.trajectories)
    with pytest.raises(TypeError, match="x0"):
        simulate(ref, plant, law, parse_trigger("continuous", H))
    x0 = initial_state(plant, plan.trajectories, ref)
    runs = simulate(ref, plant, law, parse_trigger("continuous", H), x0=x0)
    assert np.all(np.isfinite(runs.X)) and np.array_equal(runs.X[0, 0], x0)


@pytest.mark.parametrize("value, text", [(None, "-"), (math.inf, "inf"), (-math.inf, "-inf"),
                                         (0.1 + 0.2, "0.3"), (-1234567.0, "-1.23457e+06")])
def test_summary_numbers_print_unknown_as_a_dash(value, text):
    """The plan summary printed ``_num(report.bound)`` and ``_num(plan.robustness)``,
    both Optional: None raised TypeError (a traceback, exit 70) instead of a line. None
    prints as "-", as the gap does (``_percent``); numbers as before."""
    assert _num(value) == text
    if value is not None and math.isfinite(value):
        assert math.isclose(float(_num(value)), value, rel_tol=1e-5)


def test_help_width_without_a_standard_output(monkeypatch):
    """``sys.__stdout__`` is None under pythonw or a daemon (typeshed: Optional): the help
    width is then shutil's fallback, 80 columns, as shutil answers (and as before, when
    ``None.fileno`` raised an AttributeError that was caught)."""
    import shutil
    import sys

    from stlplan import cli
    monkeypatch.delenv("COLUMNS", raising=False)
    monkeypatch.setattr(sys, "__stdout__", None)
    assert cli.terminal_columns() == shutil.get_terminal_size().columns == 80
