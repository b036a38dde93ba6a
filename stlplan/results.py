"""The Plan: what a backend returns, in one form for every backend and command.

(Not ``plan.py``: that module name would shadow the function ``stlplan.plan``.)

A plan holds each agent's sampled trajectory (times in time units, states,
inputs), the solver's report, and the robustness that the *monitor* computed on
the plan's own samples (never the solver's claim). ``to_json`` writes schema
``stlplan.plan/1``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from stlplan.logic.trace import Trace
from stlplan.status import Status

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
    sos_sets: int = 0            #: SOS1 sets (their members are not counted as binaries)


@dataclass(frozen=True)
class Plan:
    mission: str
    backend: str
    status: Status               #: one vocabulary for every backend (stlplan.status)
    trajectories: tuple[Trajectory, ...] = ()
    report: SolverReport | None = None
    robustness: float | None = None
    milp_robustness: float | None = None
    notes: tuple[str, ...] = field(default=())
    #: backend-specific sizes and times (e.g. automaton locations, product states)
    stats: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status.of(self.status))

    @property
    def satisfied(self) -> bool:
        return self.robustness is not None and self.robustness > 0

    @property
    def exit_code(self) -> int:
        """The command's exit code for this plan (``stlplan.status.exit_code``)."""
        from stlplan.status import exit_code
        return exit_code(self.status, self.satisfied if self.trajectories else None)

    def trace(self) -> Trace:
        """The plan as a monitorable trace (``trajectories_trace``)."""
        return trajectories_trace(self.trajectories)

    def to_json(self) -> str:
        body = {
            "schema": SCHEMA, "mission": self.mission, "backend": self.backend,
            "status": self.status.value, "robustness": _json_num(self.robustness),
            "satisfied": self.satisfied, "milp_robustness": _json_num(self.milp_robustness),
            "notes": list(self.notes), "stats": dict(self.stats),
            "report": None if self.report is None else {
                k: _json_num(v) for k, v in self.report.__dict__.items()},
            "agents": {tr.agent: {
                "times": tr.times.tolist(),
                "states": {n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)},
                "inputs": {n: tr.inputs[:, j].tolist() for j, n in enumerate(tr.input_names)},
            } for tr in self.trajectories},
        }
        return json.dumps(body, indent=1, allow_nan=True) + "\n"

    @classmethod
    def read(cls, path: str) -> Plan:
        """The plan in the file ``path`` (``from_json``); a missing or unreadable file
        raises StlplanError naming it."""
        from pathlib import Path

        from stlplan.errors import StlplanError
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise StlplanError(f"no such plan file: {path}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise StlplanError(f"cannot read plan file {path}: {exc}") from None
        return cls.from_json(text, path)

    @classmethod
    def from_json(cls, text: str, source: str = "<plan>") -> Plan:
        """Read what ``to_json`` wrote; a malformed file raises StlplanError naming
        ``source`` and what is wrong."""
        from stlplan.errors import StlplanError
        try:
            body = json.loads(text)
        except json.JSONDecodeError as exc:
            raise StlplanError(f"{source}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
        if not isinstance(body, dict) or body.get("schema") != SCHEMA:
            raise StlplanError(f"{source}: not a stlplan plan (expected schema {SCHEMA!r})")
        try:
            trajs = []
            for agent, a in body["agents"].items():
                states = {k: np.asarray(v, float) for k, v in a["states"].items()}
                inputs = {k: np.asarray(v, float) for k, v in a["inputs"].items()}
                times = np.asarray(a["times"], float)
                n = len(times)
                trajs.append(Trajectory(
                    agent, times, tuple(states),
                    np.column_stack(list(states.values())) if states else np.zeros((n, 0)),
                    tuple(inputs),
                    np.column_stack(list(inputs.values())) if inputs
                    else np.zeros((max(n - 1, 0), 0))))
            rep = body.get("report")
            report = None if rep is None else SolverReport(**rep)
            return cls(body["mission"], body["backend"], body["status"], tuple(trajs), report,
                       _float(body.get("robustness")), _float(body.get("milp_robustness")),
                       tuple(body.get("notes", ())), dict(body.get("stats", {})))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise StlplanError(f"{source}: malformed plan: {type(exc).__name__}: {exc}") from None


def trajectories_trace(trajectories: tuple[Trajectory, ...]) -> Trace:
    """Sampled trajectories (on one time grid) as a monitorable trace: columns
    ``agent.state`` and ``agent.input`` (the last input is held at the final sample)."""
    cols: dict[str, np.ndarray] = {}
    for tr in trajectories:
        for j, name in enumerate(tr.state_names):
            cols[f"{tr.agent}.{name}"] = tr.states[:, j]
        held = np.vstack([tr.inputs, tr.inputs[-1:]]) if len(tr.inputs) else tr.inputs
        for j, name in enumerate(tr.input_names):
            cols[f"{tr.agent}.{name}"] = held[:, j]
    return Trace(trajectories[0].times, cols)


def _json_num(v):
    """A number for JSON: NaN (no value) becomes null."""
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


def _float(v) -> float | None:
    return None if v is None else float(v)


EXECUTION_SCHEMA = "stlplan.execution/1"


@dataclass(frozen=True)
class Execution:
    """What a plant did when tracking a plan (``stlplan.control.track``).

    ``trajectories`` are sampled at the simulation rate (times in time units, the
    true states, the held inputs). ``updates`` holds, per agent, the instants at which
    the controller recomputed its input; ``events`` lists (time, agent, what) for
    updates, alarms and replans; ``alarms`` (time, lower, upper) the instants at which
    the online monitor's bound fell below the alarm threshold. ``monitor_times``,
    ``lower``, ``upper``: the online robustness bounds after each monitored sample.
    ``robustness`` is the offline monitor's value of the executed trajectory against
    the ORIGINAL formula (simulation rate); ``online_robustness`` the online monitor's
    final value (monitor rate). ``max_deviation`` (metres): the largest distance of an
    agent's position from its reference; ``tube`` the tube radius it is judged by.
    """

    mission: str
    plant: str
    controller: str
    trigger: str
    rate: float                                  # simulation rate, Hz
    trajectories: tuple[Trajectory, ...]
    updates: tuple[np.ndarray, ...]
    events: tuple[tuple[float, str, str], ...] = ()
    alarms: tuple[tuple[float, float, float], ...] = ()
    monitor_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    robustness: float | None = None
    online_robustness: float | None = None
    max_deviation: float = 0.0
    tube: float | None = None
    disturbance: float = 0.0
    noise: float = 0.0
    seed: int = 0
    notes: tuple[str, ...] = ()

    @property
    def satisfied(self) -> bool:
        return self.robustness is not None and self.robustness > 0

    @property
    def samples(self) -> int:
        """Simulation samples summed over agents."""
        return sum(len(tr.times) for tr in self.trajectories)

    @property
    def n_updates(self) -> int:
        return sum(len(u) for u in self.updates)

    @property
    def min_inter_event(self) -> float | None:
        """The smallest time between two updates of one agent (None: fewer than two)."""
        gaps = [np.diff(u) for u in self.updates if len(u) > 1]
        return float(min(g.min() for g in gaps)) if gaps else None

    @property
    def within_tube(self) -> bool | None:
        return None if self.tube is None else self.max_deviation <= self.tube

    def trace(self) -> Trace:
        """The executed trajectory as a monitorable trace (``trajectories_trace``)."""
        return trajectories_trace(self.trajectories)

    def to_json(self) -> str:
        def arr(a):
            return [None if not np.isfinite(v) else float(v) for v in a] \
                if a.dtype.kind == "f" else a.tolist()
        body = {
            "schema": EXECUTION_SCHEMA, "mission": self.mission, "plant": self.plant,
            "controller": self.controller, "trigger": self.trigger, "rate": self.rate,
            "robustness": _json_num(self.robustness), "satisfied": self.satisfied,
            "online_robustness": _json_num(self.online_robustness),
            "samples": self.samples, "updates_total": self.n_updates,
            "min_inter_event": _json_num(self.min_inter_event),
            "max_deviation": self.max_deviation, "tube": _json_num(self.tube),
            "within_tube": self.within_tube,
            "disturbance": self.disturbance, "noise": self.noise, "seed": self.seed,
            "notes": list(self.notes),
            "events": [{"time": t, "agent": a, "what": w} for t, a, w in self.events],
            "alarms": [{"time": t, "lower": _json_num(lo), "upper": _json_num(hi)}
                       for t, lo, hi in self.alarms],
            "online": {"times": self.monitor_times.tolist(), "lower": arr(self.lower),
                       "upper": arr(self.upper),
                       "note": "null is an unbounded bound (+-inf)"},
            "agents": {tr.agent: {
                "times": tr.times.tolist(),
                "updates": u.tolist(),
                "states": {n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)},
                "inputs": {n: tr.inputs[:, j].tolist() for j, n in enumerate(tr.input_names)},
            } for tr, u in zip(self.trajectories, self.updates, strict=True)},
        }
        return json.dumps(body, indent=1) + "\n"
