"""The Plan: what a backend returns, in one form for every backend and command.

(Not ``plan.py``: that module name would shadow the function ``stlplan.plan``.)

A plan holds each agent's sampled trajectory (times in time units, states,
inputs), the solver's report, and the robustness that the *monitor* computed on
the plan's own samples (never the solver's claim). ``to_json`` writes schema
``stlplan.plan/2`` (/1 plus the guarantee and, for the bernstein backend, each agent's
Bezier control points and the segment durations); ``from_json`` reads /1 and /2.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np

from stlplan.logic.trace import Trace
from stlplan.status import Status

SCHEMA = "stlplan.plan/2"
#: the plan schemas ``from_json`` reads (older ones lack the guarantee and coefficients)
READABLE_SCHEMAS = ("stlplan.plan/1", SCHEMA)
#: what a plan's verdict holds for: at its samples only, between samples for obstacle
#: avoidance (the MILP's inter-sample rows), or at every instant (bernstein backend)
GUARANTEES = ("sampled", "inter-sample", "continuous-time certified")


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
    #: the mission's fingerprint (stlplan.mission.fingerprint); None in older files
    fingerprint: str | None = None
    #: per agent, Bezier control points (K, N+1, d) of K segments (bernstein backend)
    coefficients: Mapping[str, np.ndarray] = field(default_factory=dict)
    #: the K segments' durations (time units), from t = 0
    durations: tuple[float, ...] = ()
    guarantee: str = "sampled"      #: one of GUARANTEES
    #: what the plan was made with (solver and its version, time limit, seed, margin,
    #: avoidance, ...: numbers and strings), so that it can be reproduced
    settings: Mapping[str, float | str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status.of(self.status))

    def evaluate(self, t) -> dict[str, np.ndarray]:
        """Each agent's position at times ``t`` (array, time units within the plan), from
        the Bezier coefficients (any t, not only samples), else linearly between samples:
        {agent: (len(t), d)}."""
        from stlplan.smooth.bernstein import evaluate
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self.coefficients:
            out = {}
            for tr in self.trajectories:
                cols = [tr.state_names.index(n) for n in ("x", "y", "z") if n in tr.state_names]
                out[tr.agent] = np.column_stack([np.interp(t, tr.times, tr.states[:, j])
                                                 for j in cols])
            return out
        edges = np.concatenate([[0.0], np.cumsum(self.durations)])
        k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(self.durations) - 1)
        out = {}
        for agent, ctrl in self.coefficients.items():
            vals = np.empty((len(t), ctrl.shape[2]))
            for seg in np.unique(k):
                sel = k == seg
                vals[sel] = evaluate(ctrl[seg], t[sel], edges[seg], edges[seg + 1])
            out[agent] = vals
        return out

    def at(self, t: float) -> dict[str, np.ndarray]:
        """Each agent's position at the single time ``t``: {agent: (d,)}."""
        return {a: v[0] for a, v in self.evaluate([t]).items()}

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
        """Strict JSON, schema ``stlplan.plan/2`` (infinities as ``stlplan.io.strict``)."""
        from stlplan.io import dumps_json
        body = {
            "schema": SCHEMA, "mission": self.mission, "backend": self.backend,
            "status": self.status.value, "robustness": self.robustness,
            "satisfied": self.satisfied, "milp_robustness": self.milp_robustness,
            "notes": list(self.notes), "stats": dict(self.stats),
            "settings": dict(self.settings),
            "fingerprint": self.fingerprint, "guarantee": self.guarantee,
            "durations": list(self.durations),
            "coefficients": {a: c.tolist() for a, c in self.coefficients.items()},
            "report": None if self.report is None else dict(self.report.__dict__),
            "agents": {tr.agent: {
                "times": tr.times.tolist(),
                "states": {n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)},
                "inputs": {n: tr.inputs[:, j].tolist() for j, n in enumerate(tr.input_names)},
            } for tr in self.trajectories},
        }
        return dumps_json(body)

    @classmethod
    def read(cls, path: str) -> Plan:
        """The plan in the file ``path``, validated (``from_json``); a missing, unreadable
        or malformed file raises StlplanError naming it and the field."""
        from stlplan.io import read_json
        return _PlanReader(str(path)).plan(read_json(path, "plan"))

    @classmethod
    def from_json(cls, text: str, source: str = "<plan>") -> Plan:
        """Read what ``to_json`` wrote, validated against schema ``stlplan.plan/1``:
        required fields and their types, finite samples, equal lengths, one uniform
        strictly increasing time grid shared by all agents. A malformed text raises
        StlplanError naming ``source`` and the field, e.g.
        ``p.json: malformed plan: agents.r.states.x[3]: expected a finite number of
        magnitude at most 1e9, got 1e+300``."""
        from stlplan.io import loads_json
        return _PlanReader(source).plan(loads_json(text, source, "plan"))


def _show(v) -> str:
    """A JSON value as the file spells it, cut short."""
    text = json.dumps(v)
    return text if len(text) <= 40 else text[:37] + "..."


#: the largest magnitude of a plan's sample (time units, metres, ...): far beyond any
#: workspace, far below where squares and products of samples overflow
SAMPLE_LIMIT = 1e9


class _PlanReader:
    """The one validating reader of plan files (schema ``stlplan.plan/1``): each check
    names the file and the field that fails it."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, expected: str, got) -> NoReturn:
        from stlplan.errors import StlplanError
        raise StlplanError(f"{self.source}: malformed plan: {where}: expected {expected}, "
                           f"got {_show(got)}")

    def field(self, body: dict, key: str, kind: type | tuple, expected: str, where: str = "",
              default=KeyError):
        if key not in body:
            if default is KeyError:
                from stlplan.errors import StlplanError
                raise StlplanError(f"{self.source}: malformed plan: {where}{key}: missing "
                                   f"(expected {expected})")
            return default
        v = body[key]
        if not isinstance(v, kind) or (isinstance(v, bool) and bool not in
                                       (kind if isinstance(kind, tuple) else (kind,))):
            self.fail(where + key, expected, v)
        return v

    def number(self, v, where: str) -> float | None:
        """A number, "inf"/"-inf" or null (``stlplan.io.json_number``)."""
        from stlplan.errors import StlplanError
        from stlplan.io import json_number
        try:
            return json_number(v, where)
        except StlplanError:
            self.fail(where, 'a number, "inf", "-inf" or null', v)

    def samples(self, v, where: str, n: int | None) -> np.ndarray:
        """A list of finite numbers of magnitude at most SAMPLE_LIMIT (of length ``n``
        unless None)."""
        if not isinstance(v, list):
            self.fail(where, "a list of numbers", v)
        for k, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) \
                    or not abs(x) <= SAMPLE_LIMIT:
                self.fail(f"{where}[{k}]", f"a finite number of magnitude at most "
                          f"{SAMPLE_LIMIT:.0e}".replace("e+0", "e"), x)
        if n is not None and len(v) != n:
            from stlplan.errors import StlplanError
            raise StlplanError(f"{self.source}: malformed plan: {where}: expected {n} "
                               f"samples, got {len(v)}")
        return np.asarray(v, dtype=float).reshape(len(v))

    def columns(self, body, where: str, n: int) -> dict[str, np.ndarray]:
        if not isinstance(body, dict):
            self.fail(where, "an object of named sample lists", body)
        return {k: self.samples(v, f"{where}.{k}", n) for k, v in body.items()}

    def times(self, v, where: str) -> np.ndarray:
        from stlplan.logic.trace import first_irregular
        t = self.samples(v, where, None)
        if len(t) == 0:
            self.fail(where, "at least one sample", v)
        bad = first_irregular(t)
        if bad is not None:
            self.fail(f"{where}[{bad}]", "uniformly spaced, strictly increasing time stamps",
                      float(t[bad]))
        return t

    def trajectory(self, agent: str, a, grid: np.ndarray | None) -> Trajectory:
        where = f"agents.{agent}"
        if not isinstance(a, dict):
            self.fail(where, "an object with times, states, inputs", a)
        times = self.times(self.field(a, "times", list, "a list of time stamps", where + "."),
                           where + ".times")
        if grid is not None and not np.array_equal(times, grid):
            self.fail(where + ".times", "the same time stamps as the first agent's",
                      times.tolist())
        n = len(times)
        states = self.columns(self.field(a, "states", dict, "an object", where + "."),
                              where + ".states", n)
        inputs = self.columns(self.field(a, "inputs", dict, "an object", where + "."),
                              where + ".inputs", max(n - 1, 0))
        return Trajectory(
            agent, times, tuple(states),
            np.column_stack(list(states.values())) if states else np.zeros((n, 0)),
            tuple(inputs),
            np.column_stack(list(inputs.values())) if inputs else np.zeros((max(n - 1, 0), 0)))

    def report(self, rep) -> SolverReport | None:
        """The solver report: each field of ``SolverReport`` by its declared type (str;
        int: a count >= 0; float: a number, "inf", "-inf" or null, seconds >= 0); fields
        with a default may be missing (older files), unknown fields are refused."""
        if rep is None:
            return None
        if not isinstance(rep, dict):
            self.fail("report", "an object or null", rep)
        fields = {f.name: f for f in dataclasses.fields(SolverReport)}
        for key in rep:
            if key not in fields:
                self.fail(f"report.{key}", "no such field (fields: " + ", ".join(fields)
                          + ")", rep[key])
        args = {}
        for name, f in fields.items():
            has_default = f.default is not dataclasses.MISSING
            if has_default and name not in rep:
                continue
            if f.type == "str":
                args[name] = self.field(rep, name, str, "a string", "report.")
            elif f.type == "int":
                args[name] = self.field(rep, name, int, "a whole number >= 0", "report.")
                if args[name] < 0:
                    self.fail(f"report.{name}", "a whole number >= 0", args[name])
            else:
                args[name] = self.number(self.field(rep, name, (int, float, str, type(None)),
                                                    "a number", "report."), f"report.{name}")
                seconds = args[name]
                if name.endswith("_seconds") and (seconds is None or not seconds >= 0):
                    self.fail(f"report.{name}", "a number of seconds >= 0", rep[name])
        return SolverReport(**args)

    def plan(self, body) -> Plan:
        from stlplan.errors import StlplanError
        if not isinstance(body, dict) or body.get("schema") not in READABLE_SCHEMAS:
            got = body.get("schema") if isinstance(body, dict) else None
            raise StlplanError(f"{self.source}: not a stlplan plan (expected schema "
                               + " or ".join(repr(v) for v in READABLE_SCHEMAS)
                               + (f", got {_show(got)})" if got is not None else ")"))
        text = {k: self.field(body, k, str, "a string") for k in ("mission", "backend", "status")}
        try:
            status = Status.of(text["status"])
        except StlplanError as exc:
            raise StlplanError(f"{self.source}: malformed plan: status: {exc.message}") from None
        agents = self.field(body, "agents", dict, "an object of agents' trajectories")
        trajs: list[Trajectory] = []
        for name, a in agents.items():
            trajs.append(self.trajectory(name, a, trajs[0].times if trajs else None))
        notes = self.field(body, "notes", list, "a list of strings", default=[])
        for k, note in enumerate(notes):
            if not isinstance(note, str):
                self.fail(f"notes[{k}]", "a string", note)
        stats = self.field(body, "stats", dict, "an object", default={})
        settings = self.field(body, "settings", dict, "an object", default={})
        for what, values in (("stats", stats), ("settings", settings)):
            for k, v in values.items():
                if not isinstance(v, (int, float, str)) or v is True or v is False:
                    self.fail(f"{what}.{k}", "a number or a string", v)
        fingerprint = self.field(body, "fingerprint", (str, type(None)), "a string or null",
                                 default=None)
        return Plan(text["mission"], text["backend"], status, tuple(trajs),
                    self.report(body.get("report")),
                    self.number(body.get("robustness"), "robustness"),
                    self.number(body.get("milp_robustness"), "milp_robustness"),
                    tuple(notes), dict(stats), fingerprint, *self.smooth(body),
                    settings=dict(settings))

    def smooth(self, body: dict) -> tuple[dict, tuple[float, ...], str]:
        """(coefficients, durations, guarantee) of a /2 plan; a /1 plan has none and the
        "sampled" guarantee. Coefficients: per agent a (K, N+1, d) nested list of finite
        numbers, K = len(durations), durations > 0."""
        guarantee = self.field(body, "guarantee", str, "a string", default="sampled")
        if guarantee not in GUARANTEES:
            self.fail("guarantee", "one of " + ", ".join(GUARANTEES), guarantee)
        durations = self.field(body, "durations", list, "a list of durations", default=[])
        dur = tuple(float(d) for d in self.samples(durations, "durations", None))
        if any(d <= 0 for d in dur):
            self.fail("durations", "positive durations", durations)
        coeffs = {}
        for agent, c in self.field(body, "coefficients", dict, "an object",
                                   default={}).items():
            where = f"coefficients.{agent}"
            try:
                arr = np.asarray(c, dtype=float)
            except (TypeError, ValueError):
                self.fail(where, "a (segments, degree+1, dim) array of numbers", c)
            if arr.ndim != 3 or arr.shape[0] != len(dur) or arr.shape[1] < 1 \
                    or not (np.abs(arr) <= SAMPLE_LIMIT).all():
                self.fail(where, f"a ({len(dur)}, degree+1, dim) array of finite numbers", c)
            coeffs[agent] = arr
        return coeffs, dur, guarantee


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
    ``interrupted``: the simulation was stopped by Ctrl-C (issue 14) and the
    trajectories end where it stopped. A partial execution is not judged: its
    ``robustness`` is None and ``satisfied`` None (the online bounds ``lower``/``upper``
    say what is still possible), ``within_tube`` is None unless it already left the
    tube; its JSON says ``"status": "interrupted"`` (``"complete"`` otherwise).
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
    interrupted: bool = False

    @property
    def status(self) -> str:
        """``interrupted`` (Ctrl-C stopped the simulation) or ``complete``."""
        return Status.INTERRUPTED.value if self.interrupted else "complete"

    @property
    def satisfied(self) -> bool | None:
        """Robustness > 0; None for an interrupted (partial, not judged) execution."""
        if self.interrupted:
            return None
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
        """Whether the deviation stayed within ``tube``; None without a tube, or for an
        interrupted execution still inside it (the rest was not simulated)."""
        if self.tube is None:
            return None
        inside = self.max_deviation <= self.tube
        return None if inside and self.interrupted else inside

    def trace(self) -> Trace:
        """The executed trajectory as a monitorable trace (``trajectories_trace``)."""
        return trajectories_trace(self.trajectories)

    def to_json(self) -> str:
        """Strict JSON, schema ``stlplan.execution/1``: +-inf (an unbounded online bound,
        say) is written ``"inf"``/``"-inf"``, NaN ``null`` (``stlplan.io.strict``)."""
        from stlplan.io import dumps_json
        body = {
            "schema": EXECUTION_SCHEMA, "mission": self.mission, "plant": self.plant,
            "controller": self.controller, "trigger": self.trigger, "rate": self.rate,
            "status": self.status, "robustness": self.robustness, "satisfied": self.satisfied,
            "online_robustness": self.online_robustness,
            "samples": self.samples, "updates_total": self.n_updates,
            "min_inter_event": self.min_inter_event,
            "max_deviation": self.max_deviation, "tube": self.tube,
            "within_tube": self.within_tube,
            "disturbance": self.disturbance, "noise": self.noise, "seed": self.seed,
            "notes": list(self.notes),
            "events": [{"time": t, "agent": a, "what": w} for t, a, w in self.events],
            "alarms": [{"time": t, "lower": lo, "upper": hi} for t, lo, hi in self.alarms],
            "online": {"times": self.monitor_times.tolist(), "lower": self.lower.tolist(),
                       "upper": self.upper.tolist()},
            "agents": {tr.agent: {
                "times": tr.times.tolist(),
                "updates": u.tolist(),
                "states": {n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)},
                "inputs": {n: tr.inputs[:, j].tolist() for j, n in enumerate(tr.input_names)},
            } for tr, u in zip(self.trajectories, self.updates, strict=True)},
        }
        return dumps_json(body)
