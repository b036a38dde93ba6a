"""Does a plan belong to a mission? The mission's fingerprint, and the check of a plan.

The check is the one every command reading a plan together with a spec runs (issue 13).

The fingerprint is the sha256 of the mission's canonical text (``mission_text``,
``stlplan fmt``) without the lines that do not change what a plan must be: the
``mission`` name line (the plan names its mission separately), ``option`` lines
(solver, time limit, margin: how it was planned) and the objective (which plan was
preferred). What remains is the dialect, time step and horizon, workspace, regions and
obstacles, every agent (model, parameters, start, bounds, size), the requirements and
the network: a plan made for a spec that differs in any of them is refused.

Plans written before fingerprints existed carry none; they are still checked by what
they do carry: mission name, agent names, state and input names, sample times
(k * dt for k = 0..N, N = horizon / dt) and finite values.
"""

from __future__ import annotations

import hashlib

import numpy as np

from stlplan.errors import StlplanError
from stlplan.mission.model import Mission
from stlplan.mission.printer import mission_text
from stlplan.results import Plan

_IGNORED = ("mission ", "option ", "minimize ", "maximize ")


def fingerprint(mission: Mission) -> str:
    """Return ``sha256:<hex>`` of the mission's canonical text (see the module docstring).

    Parameters
    ----------
    mission : Mission
        The mission.

    Returns
    -------
    str
        The fingerprint of its canonical text without its name, options and objective.
    """
    lines = [ln for ln in mission_text(mission).splitlines() if not ln.startswith(_IGNORED)]
    digest = hashlib.sha256("\n".join(lines).encode("utf-8")).hexdigest()
    return f"sha256:{digest}"


def check_plan_matches(mission: Mission, plan: Plan, plan_file: str = "the plan",
                       spec_file: str = "the spec") -> None:
    """Raise StlplanError (naming ``plan_file`` and ``spec_file``) unless ``plan`` fits.

    Parameters
    ----------
    mission : Mission
        The mission read from ``spec_file``.
    plan : Plan
        The plan read from ``plan_file``.
    plan_file, spec_file : str
        How messages name the two inputs.

    Raises
    ------
    StlplanError
        Unless ``plan`` is a plan of ``mission``: same mission name and, when the plan
        has one, fingerprint; the same agents with the mission's state and input
        names; samples at k * dt for k = 0..N (N the mission's steps) with N inputs;
        every number finite.
    """
    if plan.mission != mission.name:
        raise StlplanError(f"{plan_file} is a plan of mission {plan.mission!r}; {spec_file} "
                           f"is mission {mission.name!r}")
    if plan.fingerprint is not None and plan.fingerprint != fingerprint(mission):
        raise StlplanError(f"{plan_file} was planned for another version of mission "
                           f"{mission.name!r} than {spec_file} (the mission fingerprints "
                           "differ: time step, horizon, regions, agents or requirements "
                           "changed)", hint="plan the mission again")
    if not plan.trajectories:
        raise StlplanError(f"{plan_file} has no trajectories (status {plan.status})")
    have = [tr.agent for tr in plan.trajectories]
    want = [a.name for a in mission.agents]
    if sorted(have) != sorted(want):
        raise StlplanError(f"{plan_file} has agents {', '.join(have)}; mission "
                           f"{mission.name} ({spec_file}) has {', '.join(want)}")
    times = np.arange(mission.steps + 1) * mission.dt
    for tr in plan.trajectories:
        _check_trajectory(mission, tr, times, plan_file, spec_file)


def _check_trajectory(mission: Mission, tr, times: np.ndarray, plan_file: str,
                      spec_file: str) -> None:
    agent = mission.agent(tr.agent)
    for what, got, expected in (("states", tr.state_names, agent.states),
                                ("inputs", tr.input_names, agent.inputs)):
        if tuple(got) != tuple(expected):
            raise StlplanError(f"{plan_file}: agent {tr.agent} has {what} "
                               f"{', '.join(got) or '(none)'}; its model in {spec_file} has "
                               f"{', '.join(expected)}")
    N = len(times) - 1
    if len(tr.times) != N + 1 or tr.states.shape[0] != N + 1 or tr.inputs.shape[0] != N:
        raise StlplanError(f"{plan_file}: agent {tr.agent} has {len(tr.times)} samples and "
                           f"{tr.inputs.shape[0]} inputs; mission {mission.name} (time step "
                           f"{mission.dt:g}, horizon {mission.horizon:g}) needs {N + 1} "
                           f"samples and {N} inputs")
    for what, arr in (("times", tr.times), ("states", tr.states), ("inputs", tr.inputs)):
        if not np.all(np.isfinite(arr)):
            raise StlplanError(f"{plan_file}: agent {tr.agent} has {what} that are not "
                               "finite numbers (NaN or infinity)")
    for name, want in agent.start.items():      # track and verify begin at the plan's
        if name in tr.state_names:               # first sample: it must be the start
            got = float(tr.states[0, list(tr.state_names).index(name)])
            if abs(got - want) > 1e-5 * (1.0 + abs(want)):
                raise StlplanError(f"{plan_file}: agent {tr.agent} starts at {name} = "
                                   f"{got:.6g}; its start in {spec_file} is {want:g}",
                                   hint="plan the mission again")
    if not np.allclose(tr.times, times, rtol=0.0, atol=1e-9 * max(1.0, mission.horizon)):
        raise StlplanError(f"{plan_file}: agent {tr.agent}'s sample times are not k * "
                           f"{mission.dt:g} for k = 0..{N} (the time step of {spec_file})")
