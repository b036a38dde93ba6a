"""The falsifier's optimisers on analytic functions (issue 19): each finds the minimum
of a shifted sphere and of a Rosenbrock valley within a budget, respects the budget
and the unit cube, and is reproducible by seed."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.campaign.optimisers import OPTIMISERS, Trace, make_optimiser, run
from stlplan.errors import StlplanError

CENTRE = np.array([0.2, 0.7, 0.9, 0.15])


def sphere(Z: np.ndarray) -> np.ndarray:
    return ((Z - CENTRE) ** 2).sum(axis=1)


def rosenbrock(Z: np.ndarray) -> np.ndarray:
    """Rosenbrock on [0, 1]^2 scaled from [-2, 2]^2: minimum 0 at x = y = 1 -> (0.75, 0.75)."""
    x, y = 4 * Z[:, 0] - 2, 4 * Z[:, 1] - 2
    return (1 - x) ** 2 + 100 * (y - x * x) ** 2


#: what each reaches on the sphere within 400 evaluations: the learning optimisers
#: converge, the sampling baselines only get close (a random point of 400 in 4-D)
SPHERE_TOL = {"cmaes": 1e-5, "annealing": 1e-5, "nelder-mead": 1e-5, "random": 0.05, "lhs": 0.05}


@pytest.mark.parametrize("name", OPTIMISERS)
def test_sphere_minimum_found_within_the_budget(name):
    calls = []

    def f(Z):
        calls.append(len(Z))
        assert Z.shape[1] == 4 and (Z >= 0).all() and (Z <= 1).all()
        return sphere(Z)

    tr = run(make_optimiser(name, 4, seed=3, batch=8), f, budget=400)
    assert tr.evaluations == sum(calls) == 400
    assert tr.best_value == pytest.approx(sphere(tr.best_point[None])[0])
    assert tr.best_value < SPHERE_TOL[name]
    # the best so far is the running minimum of every value seen
    assert tr.best_so_far()[-1] == min(tr.values) == tr.best_value


@pytest.mark.parametrize("name", ["cmaes", "annealing", "nelder-mead"])
def test_rosenbrock_valley(name):
    tr = run(make_optimiser(name, 2, seed=1, batch=8), rosenbrock, budget=1500)
    assert tr.best_value < 1e-3
    assert np.allclose(tr.best_point, [0.75, 0.75], atol=0.02)


@pytest.mark.parametrize("name", OPTIMISERS)
def test_reproducible_by_seed(name):
    a = run(make_optimiser(name, 4, seed=5, batch=4), sphere, budget=40).values
    b = run(make_optimiser(name, 4, seed=5, batch=4), sphere, budget=40).values
    c = run(make_optimiser(name, 4, seed=6, batch=4), sphere, budget=40).values
    assert a == b
    # Nelder-Mead's first simplex is the cube's centre's, whatever the seed (the seed
    # draws its restarts); every other optimiser's points depend on the seed at once
    assert (a == c) == (name == "nelder-mead")


def test_stops_below_threshold_and_on_time():
    tr = run(make_optimiser("random", 2, seed=0, batch=5), lambda Z: Z[:, 0] - 0.5,
             budget=1000, stop_below=0.0)
    assert tr.reason == "found" and tr.best_value < 0 and tr.evaluations % 5 == 0
    tr = run(make_optimiser("random", 2, seed=0, batch=5), lambda Z: Z[:, 0], budget=10**6,
             time_limit=1e-9)
    assert tr.reason == "time limit" and tr.evaluations == 0


def test_interrupt_keeps_the_best_so_far():
    n = [0]

    def f(Z):
        n[0] += 1
        if n[0] == 3:
            raise KeyboardInterrupt
        return sphere(Z)

    tr = run(make_optimiser("cmaes", 4, seed=0, batch=4), f, budget=100)
    assert tr.reason == "interrupted" and tr.evaluations == 8
    assert tr.best_value == min(tr.values)


def test_sequential_thread_released_when_stopped_early():
    opt = make_optimiser("nelder-mead", 4, seed=0)
    tr = run(opt, sphere, budget=3)
    assert tr.evaluations == 3
    assert opt._thread is not None and not opt._thread.is_alive()


def test_bad_names_and_empty_space():
    with pytest.raises(StlplanError, match="unknown optimiser 'bogus'"):
        make_optimiser("bogus", 2)
    with pytest.raises(StlplanError, match="empty"):
        make_optimiser("random", 0)


def test_command_lists_the_same_optimisers():
    from stlplan.campaign import falsify_command
    assert falsify_command.OPTIMIZERS == OPTIMISERS
    assert Trace().best_value == np.inf


def test_cmaes_corners_then_search_from_the_best_then_ipop():
    """CMA-ES's first batch is corners of the cube; its next generation is centred on
    the best corner; a restart doubles the population (IPOP)."""
    opt = make_optimiser("cmaes", 3, seed=2, batch=6)
    corners = opt.ask()
    assert corners.shape == (6, 3) and set(np.unique(corners)) <= {0.0, 1.0}
    values = ((corners - CENTRE[:3]) ** 2).sum(axis=1)
    opt.tell(corners, values)
    assert np.allclose(opt.ask(), opt._asked)
    assert np.allclose(opt._es.x0, corners[np.argmin(values)]) and opt._es.popsize == 6
    opt._es.stop = lambda: {"forced": True}         # a converged run: restart, twice as many
    assert len(opt.ask()) == 12 and opt._es.popsize == 12
