"""The seeds' nonsmooth OCP (stlplan.smooth.ocp): the Bernstein solution converges to
the analytic bang-bang optimum, checked against an independent integration."""

import math

import numpy as np
from scipy.integrate import solve_ivp

from stlplan.smooth import bernstein as bz
from stlplan.smooth import ocp


def test_analytic_optimum_meets_the_boundary_conditions():
    # independent: integrate y' = y + u* from y(0) = 4 and compare with y(2) = 39.392
    ts = ocp.switch_time()
    assert abs(ts - 1.096) < 1e-3
    sol = solve_ivp(lambda t, y: y + (2.0 if t < ts else 0.0), (0, 2), [4.0],
                    max_step=1e-3, rtol=1e-10, atol=1e-10)
    assert abs(sol.y[0, -1] - 39.392) < 1e-3
    t = np.linspace(0, 2, 20001)
    y, u = ocp.optimum(t)
    assert abs(np.trapezoid(3 * u - 2 * y, t) - ocp.optimal_cost()) < 1e-3  # u* jumps once


def test_errors_decrease_with_degree_and_solutions_are_feasible():
    results = ocp.error_table((10, 20, 50))
    errs = [r.cost_error for r in results]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.12
    for r in results:
        # every solution is a true trajectory: simulate its own input, compare endpoints
        def rhs(s, y, ctrl=r.u_ctrl):
            return y + float(bz.evaluate(ctrl, [s], 0.0, 2.0)[0])
        sim = solve_ivp(rhs, (0, 2), [4.0], rtol=1e-10, atol=1e-10)
        assert abs(sim.y[0, -1] - ocp.YF) < 1e-5
        assert r.u_ctrl.min() >= -1e-7 and r.u_ctrl.max() <= 2 + 1e-7
        assert r.cost >= ocp.optimal_cost() - 1e-6     # no transcription beats the optimum
    assert math.isfinite(results[-1].u_error_l1)
