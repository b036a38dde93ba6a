"""The Plan: what a backend returns, in one form for every backend and command.

A plan holds each agent's sampled trajectory (times in time units, states,
inputs), the solver's report, and the robustness that the *monitor* computed on
the plan's own samples (never the solver's claim). ``to_json`` writes schema
``stlplan.plan/1``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from stlplan.logic.trace import Trace

SCHEMA = "stlplan.plan/1"


@dataclass(frozen=True)
class Trajectory:
    """One agent: samples k = 0..N at ``times``; input k acts on [t_k, t_k+1)."""

    agent: str
    times: np.ndarray
    state_names: tuple[str, ...]
    states: np.ndarray          # (N+1, n)
    input_names: tuple[str, ...]
    inputs: np.ndarray          # (N, m)


@dataclass(frozen=True)
class SolverReport:
    solver: str
    status: str
    objective: float | None
    bound: float | None
    gap: float | None
    build_seconds: float
    solve_seconds: float
    variables: int
    binaries: int
    rows: int


@dataclass(frozen=True)
class Plan:
    mission: str
    backend: str
    status: str                  # optimal, feasible-at-time-limit, infeasible, ...
    trajectories: tuple[Trajectory, ...] = ()
    report: SolverReport | None = None
    robustness: float | None = None
    milp_robustness: float | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def satisfied(self) -> bool:
        return self.robustness is not None and self.robustness > 0

    def trace(self) -> Trace:
        """The plan as a monitorable trace: columns ``agent.state`` and ``agent.input``
        (the last input is held at the final sample)."""
        cols: dict[str, np.ndarray] = {}
        for tr in self.trajectories:
            for j, name in enumerate(tr.state_names):
                cols[f"{tr.agent}.{name}"] = tr.states[:, j]
            held = np.vstack([tr.inputs, tr.inputs[-1:]]) if len(tr.inputs) else tr.inputs
            for j, name in enumerate(tr.input_names):
                cols[f"{tr.agent}.{name}"] = held[:, j]
        return Trace(self.trajectories[0].times, cols)

    def to_json(self) -> str:
        def num(v):
            return None if v is None or (isinstance(v, float) and math.isnan(v)) else v
        body = {
            "schema": SCHEMA, "mission": self.mission, "backend": self.backend,
            "status": self.status, "robustness": num(self.robustness),
            "satisfied": self.satisfied, "milp_robustness": num(self.milp_robustness),
            "notes": list(self.notes),
            "report": None if self.report is None else {
                k: num(v) for k, v in self.report.__dict__.items()},
            "agents": {tr.agent: {
                "times": tr.times.tolist(),
                "states": {n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)},
                "inputs": {n: tr.inputs[:, j].tolist() for j, n in enumerate(tr.input_names)},
            } for tr in self.trajectories},
        }
        return json.dumps(body, indent=1, allow_nan=True) + "\n"
