"""Falsification of a tracked plan (issue 19): search inputs for a violating execution.

Search the disturbances, initial states and parameters of
``stlplan.campaign.search_space`` for an execution that violates the mission's
ORIGINAL formula.

The closed loop is the one ``stlplan track`` runs (``stlplan.control.track``): the
plan tracked on a plant with an event-triggered law at the simulation rate, judged by
the offline monitor (``stlplan.logic.robustness``) on the whole simulation-rate trace.
A batch of candidates that share the plant and controller (no parameter or gain
searched, no sensor noise, whose seeded draws depend on the number of runs) is ONE
vectorised simulation of N runs (``track.simulate``); otherwise each candidate is its
own ``track``. With ``workers`` or ``scheduler`` the batch is split over the campaign
engine (``stlplan.campaign.engine.Engine``), one work item per chunk.

The objective is the robustness, plus optional weighted terms (``Objective``). The
verdict is never the optimiser's: the best candidate is executed again through the
very path ``stlplan track --disturbance-file`` takes (``control.command.execute``), and
"falsified" means THAT execution's monitored robustness is negative; the file written
(``Falsification.to_json``) replays to the same robustness, bit for bit. Not finding a
violation within the budget proves nothing ("not falsified"; ``stlplan verify`` is what
proves a tube safe).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from stlplan.campaign.optimisers import Trace, make_optimiser, run
from stlplan.campaign.search_space import Candidates, Range, SearchSpace
from stlplan.control.command import TrackOptions, execute
from stlplan.errors import StlplanError

if TYPE_CHECKING:
    from stlplan.mission.model import Mission
    from stlplan.results import Execution, Plan

SCHEMA = "stlplan.falsification/1"
#: found.json of a cooperative mission (the loop of ``stlplan coordinate``)
COOP_SCHEMA = "stlplan.falsification.coordinate/1"
#: the tracking options that define the closed loop: recorded, and checked on replay
LOOP_FIELDS = ("plant", "controller", "trigger", "rate", "noise", "seed")
#: extra objective terms: the initial state's distance from nominal (metres, state
#: units) and the disturbance's mean size relative to its bound (0..1)
TERMS = ("initial", "energy")
NOT_A_PROOF = ("not falsified within the budget: this is not a proof of safety "
               "(that is what `stlplan verify` is for)")


@dataclass(frozen=True)
class Objective:
    """What the search minimises: robustness + sum of weight * term (``TERMS``).

    Parsed from ``robustness+0.5*initial+0.1*energy`` (``parse``).

    Parameters
    ----------
    weights : tuple of (str, float), default ()
        (term, weight >= 0) pairs; empty: the plain robustness.
    """

    weights: tuple[tuple[str, float], ...] = ()

    @classmethod
    def parse(cls, text: str | None) -> Objective:
        """Parse ``robustness[+W*TERM...]`` (None or ``robustness``: the plain robustness).

        ``StlplanError`` names ``--objective`` on a term that is not ``W*TERM`` with W a
        number >= 0 and TERM one of ``TERMS``.

        Parameters
        ----------
        text : str or None
            The ``--objective`` value, e.g. ``"robustness+0.5*initial"``; spaces are
            ignored.

        Returns
        -------
        Objective
            The weighted terms, in the order given.

        Raises
        ------
        StlplanError
            When the text does not start with ``robustness`` or a term is malformed.
        """
        if not text or text.strip() == "robustness":
            return cls()
        parts = [p.strip() for p in text.replace(" ", "").split("+")]
        if parts[0] != "robustness":
            raise StlplanError(f"--objective {text!r}: expected robustness[+W*TERM...] "
                               f"with TERM one of {', '.join(TERMS)}")
        weights = []
        for p in parts[1:]:
            m = re.fullmatch(r"([0-9.eE+-]+)\*([a-z]+)", p)
            w = float(m.group(1)) if m and _is_float(m.group(1)) else math.nan
            if not m or m.group(2) not in TERMS or not (math.isfinite(w) and w >= 0):
                raise StlplanError(f"--objective: bad term {p!r}; expected W*TERM with W a "
                                   f"number >= 0 and TERM one of {', '.join(TERMS)}")
            weights.append((m.group(2), w))
        return cls(tuple(weights))

    def __str__(self) -> str:
        return "+".join(["robustness"] + [f"{w:g}*{t}" for t, w in self.weights])

    def value(self, rho: np.ndarray, cands: Candidates) -> np.ndarray:
        """Return the objective of each candidate: ``rho`` plus the weighted terms, (N,).

        Parameters
        ----------
        rho : numpy.ndarray, shape (N,)
            The candidates' robustness (or the search's guide value).
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N,)
            ``rho + sum_t w_t term_t``.
        """
        out = np.asarray(rho, float).copy()
        for term, w in self.weights:
            out += w * self.term(term, cands)
        return out

    @staticmethod
    def term(name: str, cands: Candidates) -> np.ndarray:
        """Return term ``name`` of each candidate, (N,).

        ``initial``: the norm of the initial-state offset (state units); ``energy``: the
        disturbance's mean size relative to its bound (0..1).

        Parameters
        ----------
        name : str
            ``"initial"`` or ``"energy"`` (``TERMS``).
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N,)
            The term's value per candidate (state units for ``initial``, dimensionless for
            ``energy``; the mean size itself when the bound is 0).
        """
        n = len(cands)
        if name == "initial":
            return np.linalg.norm(cands.offsets.reshape(n, -1), axis=1)
        s = cands.signal
        size = np.linalg.norm(s.values, axis=-1).reshape(n, -1).mean(axis=1)
        return size / s.bound if s.bound > 0 else size


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass
class TrackLoop:
    """The closed loop of ``stlplan track``, as a falsification target.

    Parameters
    ----------
    plan : Plan
        The plan to track.
    mission : Mission
        The mission whose ORIGINAL formula judges each execution.
    options : TrackOptions, optional
        Plant, controller, trigger, rate, noise and seed of the loop; the disturbance
        is the search's (set to 0 here) and ``replan``, ``heading``, ``alarm`` must be
        unset.

    Raises
    ------
    StlplanError
        If ``options`` asks for replanning, a heading or an alarm.
    """

    plan: Plan
    mission: Mission
    options: TrackOptions = field(default_factory=TrackOptions)

    def __post_init__(self) -> None:
        from stlplan.control.controllers import make_controller
        from stlplan.control.plants import make_plant
        from stlplan.control.reference import Reference
        from stlplan.control.track import _default_plant, initial_state
        from stlplan.control.triggers import parse_trigger
        o = self.options
        if o.replan or o.heading is not None or o.alarm is not None:
            raise StlplanError("falsification tracks the plan as given: no --replan, "
                               "--heading or --alarm")
        name = o.plant or _default_plant(self.plan, self.mission)
        self.options = replace(o, plant=name, disturbance=0.0, tube=None)
        self.plant = make_plant(name, **o.plant_params)
        self.law = make_controller(self.plant, o.controller, **o.gains)
        self.trigger = parse_trigger(o.trigger, 1.0 / o.rate)
        self.reference = Reference.from_trajectories(self.plan.trajectories)
        self.x0 = initial_state(self.plant, self.plan.trajectories, self.reference)
        self.agents = tuple(tr.agent for tr in self.plan.trajectories)

    def space(self, bound: float | dict | tuple, pieces: int = 4, kind: str = "constant",
              initial: tuple[tuple[str, float], ...] = (), params: tuple[Range, ...] = (),
              gains: tuple[Range, ...] = ()) -> SearchSpace:
        """Build the search space over this loop's agents, plant states and plan duration.

        Parameters
        ----------
        bound : float, dict or tuple
            The disturbance bound: a number (a ball, in the plant's disturbance units) or per
            name of the plant's disturbed states (``cli_types.ellipsoid``).
        pieces : int, default 4
            Pieces of the disturbance signal over the plan's duration.
        kind : str, default "constant"
            The signal's shape on each piece (``SearchSpace``).
        initial : tuple of (str, float), default ()
            Initial-state offsets searched: (state name, largest offset in state units).
        params, gains : tuple of Range, default ()
            Plant parameters and controller gains searched.

        Returns
        -------
        SearchSpace
            The space ``falsify`` searches.

        Raises
        ------
        StlplanError
            On a bound that names no disturbed state of the plant (naming ``--disturbance``).
        """
        from stlplan.cli_types import ellipsoid
        ref, plant = self.reference, self.plant
        _check_pieces("--pieces", pieces, round((ref.end - ref.t0) * self.options.rate),
                      f"simulation steps over the plan at {self.options.rate:g} Hz")
        radius, axes = ellipsoid(bound, self.agents,
                                 tuple(plant.state_names[i] for i in plant.disturbed),
                                 "--disturbance", f"disturbed states of the {plant.name} plant")
        return SearchSpace(self.agents, plant.state_names, len(plant.disturbed),
                           radius, ref.t0, ref.end - ref.t0, pieces, kind, initial, params,
                           gains, axes=axes)

    def candidate_options(self, cands: Candidates, i: int) -> TrackOptions:
        """Return the tracking options that execute candidate ``i`` (what found.json replays).

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.
        i : int
            The candidate's index, 0..N-1.

        Returns
        -------
        TrackOptions
            The loop's options with the candidate's plant parameters, gains, disturbance
            signal and initial offset.
        """
        signal, offset = cands.one(i)
        o = self.options
        return replace(o, plant_params={**o.plant_params, **cands.params[i]},
                       gains={**o.gains, **cands.gains[i]}, disturbance_signal=signal,
                       initial_offset=offset)

    def execute(self, cands: Candidates, i: int):
        """Candidate ``i`` executed by ``stlplan track``'s own path: an Execution.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.
        i : int
            The candidate's index, 0..N-1.

        Returns
        -------
        Execution
            The run of ``control.command.execute``, its robustness from the monitor.
        """
        return execute(self.mission, self.plan, self.candidate_options(cands, i))

    def robustness(self, cands: Candidates) -> np.ndarray:
        """Return the monitored robustness of every candidate's execution, (N,).

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N,)
            The robustness of the original formula on each executed trace (NaN where an
            execution has none); one vectorised simulation when the candidates share the
            plant and controller, there is no noise, and no tube trigger meets an initial
            offset.
        """
        from stlplan.control.track import runs_robustness
        from stlplan.control.triggers import Tube
        vectorise = (cands.shared and self.options.noise == 0
                     and not (isinstance(self.trigger, Tube) and np.any(cands.offsets)))
        if not vectorise:
            return np.array([_rho(self.execute(cands, i)) for i in range(len(cands))])
        return runs_robustness(self.simulate(cands), self.agents, self.plant, self.mission)

    def simulate(self, cands: Candidates):
        """Simulate every candidate in one vectorised run (``track.Runs``).

        For candidates sharing the plant and controller, without sensor noise (see
        ``robustness``).

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        Runs
            The N simulated runs of ``track.simulate`` at the loop's rate.
        """
        from stlplan.control.track import SimulateOptions, simulate
        x0 = self.x0 if not np.any(cands.offsets) else self.x0[None] + cands.offsets
        return simulate(self.reference, self.plant, self.law, self.trigger,
                        SimulateOptions(rate=self.options.rate, runs=len(cands),
                                        seed=self.options.seed), x0=x0, signal=cands.signal)


def _rho(execution) -> float:
    return math.nan if execution.robustness is None else float(execution.robustness)


def scores(loop: Loop, cands: Candidates) -> np.ndarray:
    """Return (N, 2): each candidate's robustness and the value that guides the search.

    Both of the same sign (``CoopLoop.scores``; the robustness itself for the other loops).

    Parameters
    ----------
    loop : TrackLoop, VerifyLoop or CoopLoop
        The closed loop.
    cands : Candidates
        The decoded batch of N candidates.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Column 0 the robustness, column 1 the guide value.
    """
    if isinstance(loop, CoopLoop):
        return loop.scores(cands)
    rho = loop.robustness(cands)
    return np.stack([rho, rho], axis=1)


def evaluate_chunk(item: tuple[Loop, SearchSpace, np.ndarray]) -> np.ndarray:
    """One engine work item: the scores of a chunk of points (picklable, top level).

    Parameters
    ----------
    item : tuple
        ``(loop, space, Z)``: the loop, its search space and points Z (n, d) of the
        unit cube.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        :func:`scores` of the decoded points.
    """
    loop, space, Z = item
    return scores(loop, space.decode(Z))


@dataclass
class Falsification:
    """The outcome of ``falsify``; ``execution`` (the best input run again) gives the verdict.

    Parameters
    ----------
    loop : TrackLoop, VerifyLoop or CoopLoop
        The closed loop searched.
    space : SearchSpace
        The space searched.
    optimizer : str
        The optimiser's name.
    objective : Objective
        What was minimised.
    budget : int
        The simulation budget.
    trace : Trace
        The optimiser's record (objective values, best point, seconds, why it stopped).
    robustness_history : list of float
        The robustness of every simulation, in order.
    best : Candidates
        The best candidate by the objective (a violating one first).
    execution : Execution or Replay
        The best candidate executed again through the loop's command path; its
        robustness is the verdict's.
    """

    loop: Loop
    space: SearchSpace
    optimizer: str
    objective: Objective
    budget: int
    trace: Trace
    robustness_history: list[float]
    best: Candidates
    execution: Execution | Replay

    @property
    def robustness(self) -> float | None:
        """The robustness of the best candidate re-executed (None: no execution finished).

        Returns
        -------
        float or None
            The monitored robustness of ``execution`` (metres of clearance for a
            VerifyLoop).
        """
        return self.execution.robustness

    @property
    def falsified(self) -> bool:
        """Whether the best candidate's re-executed run violates the formula.

        Monitored by the loop's command path; an interrupted search is not judged.

        Returns
        -------
        bool
            True when not interrupted and the re-executed robustness is negative.
        """
        return (not self.interrupted and self.robustness is not None
                and self.robustness < 0)

    @property
    def simulations(self) -> int:
        """The number of simulations the search ran.

        Returns
        -------
        int
            ``trace.evaluations``.
        """
        return self.trace.evaluations

    @property
    def simulations_to_falsify(self) -> int | None:
        """1-based index of the first simulation with negative robustness (None if none).

        Returns
        -------
        int or None
            The index in ``robustness_history``, counted from 1.
        """
        return next((i + 1 for i, r in enumerate(self.robustness_history) if r < 0), None)

    @property
    def interrupted(self) -> bool:
        """Ctrl-C ended the search or the replay: the result so far, not judged.

        Returns
        -------
        bool
            True when the trace stopped with reason ``"interrupted"`` or the re-execution
            was interrupted.
        """
        return self.trace.reason == "interrupted" or bool(self.execution.interrupted)

    def verdict(self) -> str:
        """State the verdict: falsified (after how many simulations), not falsified, not judged.

        Returns
        -------
        str
            ``"falsified after N simulations"``, ``NOT_A_PROOF``, or ``"not judged: ..."``
            when interrupted.
        """
        if self.interrupted:
            return (f"not judged: interrupted (Ctrl-C) after {self.simulations} "
                    "simulations")
        if self.falsified:
            return f"falsified after {self.simulations_to_falsify} simulations"
        return NOT_A_PROOF

    def summary(self) -> dict:
        """Return what every found.json records of the search.

        Verdict, robustness, budget, simulations, the robustness of each simulation.

        Returns
        -------
        dict
            Keys ``robustness``, ``falsified``, ``verdict``, ``objective``,
            ``objective_value``, ``optimizer``, ``search_space``, ``budget``,
            ``simulations``, ``simulations_to_falsify``, ``stopped``, ``seconds`` (s) and
            ``robustness_history``.
        """
        return {
            "robustness": self.robustness, "falsified": self.falsified,
            "verdict": self.verdict(), "objective": str(self.objective),
            "objective_value": self.trace.best_value, "optimizer": self.optimizer,
            "search_space": self.space.describe(), "budget": self.budget,
            "simulations": self.simulations,
            "simulations_to_falsify": self.simulations_to_falsify,
            "stopped": self.trace.reason, "seconds": self.trace.seconds,
            "robustness_history": self.robustness_history,
        }

    def to_json(self) -> str:
        """Serialise the result as found.json: the loop, the best input and what it gave.

        Schema ``stlplan.falsification/1``: the loop options, the best input (disturbance
        knots per agent, initial offset, parameters, gains) and what it gave; ``stlplan
        track SPEC --plan PLAN --disturbance-file`` replays it. For a cooperative mission,
        schema ``stlplan.falsification.coordinate/1`` (``CoopLoop.record``), replayed by
        ``stlplan falsify SPEC --replay found.json``.

        Returns
        -------
        str
            Strict JSON text.

        Raises
        ------
        StlplanError
            For a VerifyLoop result, which is not replayable.
        """
        from stlplan.io import dumps_json
        if isinstance(self.loop, CoopLoop):
            return dumps_json(self.loop.record(self.best) | self.summary())
        if not isinstance(self.loop, TrackLoop):
            raise StlplanError("only a falsification of the track loop is replayable "
                               "(stlplan track --disturbance-file)")
        o = self.loop.options
        s = self.best.signal
        c = self.best.candidate(0)
        body = {
            "schema": SCHEMA, "mission": self.loop.mission.name,
            "fingerprint": _fingerprint(self.loop.mission),
            "loop": {k: getattr(o, k) for k in LOOP_FIELDS}
            | {"gains": dict(o.gains), "plant_params": dict(o.plant_params)},
            "disturbance": {"kind": s.kind, "pieces": s.pieces, "t0": s.t0,
                            "duration": s.duration, "bound": s.bound,
                            "agents": list(self.loop.agents), "values": c.knots.tolist()},
            "initial_offset": {"states": list(self.loop.plant.state_names),
                               "values": c.offset.tolist()},
            "plant_params": c.params, "gains": c.gains,
        }
        return dumps_json(body | self.summary())


def falsify(loop: Loop, space: SearchSpace, optimizer: str = "cmaes",
            budget: int = 100, time_limit: float | None = None, seed: int = 0,
            batch: int | None = None, objective: Objective | None = None,
            workers: int | None = None, scheduler: str | None = None) -> Falsification:
    """Search ``space`` for an execution of ``loop`` that violates the mission.

    Stops at the first violation when the objective is the plain robustness. The
    verdict is never the optimiser's: the best candidate is executed again through the
    loop's own command path and judged by the monitor (module docstring).

    Parameters
    ----------
    loop : TrackLoop, VerifyLoop or CoopLoop
        The closed loop.
    space : SearchSpace
        What is searched (``loop.space(...)``).
    optimizer : str, default "cmaes"
        One of ``OPTIMISERS``: ``"cmaes"``, ``"random"``, ``"lhs"``, ``"annealing"``,
        ``"nelder-mead"``.
    budget : int, default 100
        Most simulations run.
    time_limit : float, optional
        Wall-clock limit (s) of the search.
    seed : int, default 0
        The optimiser's seed.
    batch : int, optional
        Candidates per batch (default 8; one for the sequential annealing and
        Nelder-Mead).
    objective : Objective, optional
        Minimised; default the plain robustness.
    workers : int, optional
        Split each batch over this many campaign-engine workers.
    scheduler : str, optional
        A Dask scheduler address for the engine (``Engine``).

    Returns
    -------
    Falsification
        The search history, the best candidate and its re-executed result
        (``verdict`` "falsified" only if that execution's robustness is negative).

    Raises
    ------
    StlplanError
        On a budget < 1, an unknown optimiser, or an engine that cannot start.
    KeyboardInterrupt
        If interrupted before any simulation finished.
    """
    objective = objective or Objective()
    if budget < 1:
        raise StlplanError(f"--budget: expected a whole number of simulations >= 1, got {budget}")
    opt = make_optimiser(optimizer, space.size, seed, batch or 8)
    history: list[float] = []
    violating: list[tuple[float, np.ndarray]] = []   # the best violating point by objective
    with _Evaluator(loop, space, workers, scheduler) as rho_of:
        def evaluate(Z: np.ndarray) -> np.ndarray:
            cands = space.decode(Z)
            rho, guide = rho_of(Z, cands).T
            history.extend(float(r) for r in rho)
            value = objective.value(guide, cands)
            for i in np.flatnonzero(rho < 0):
                if not violating or value[i] < violating[0][0]:
                    violating[:] = [(float(value[i]), Z[i].copy())]
            return value
        trace = run(opt, evaluate, budget, time_limit,
                    stop_below=0.0 if not objective.weights else None)
    if trace.best_point is None:        # interrupted before any simulation finished
        raise KeyboardInterrupt
    # with extra terms the objective's best may satisfy the formula: report a violation
    best = space.decode((violating[0][1] if violating else trace.best_point)[None])
    return Falsification(loop, space, optimizer, objective, budget, trace, history, best,
                         loop.execute(best, 0))


class _Evaluator:
    """Map points to robustness, in this process or over the campaign engine.

    Over the engine, chunks of the batch are the work items; a context manager owning the
    engine.
    """

    def __init__(self, loop: Loop, space: SearchSpace, workers: int | None,
                 scheduler: str | None) -> None:
        self.loop, self.space, self.engine = loop, space, None
        if workers or scheduler:
            try:
                from stlplan.campaign.engine import Engine
            except ImportError as exc:
                raise StlplanError(f"--workers/--scheduler need the campaign engine "
                                   f"(stlplan.campaign.engine): {exc}") from None
            self.engine = Engine(scheduler=scheduler, workers=workers)
            self.parts = max(int(workers or 2), 1)

    def __enter__(self):
        if self.engine is not None:
            self.engine.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.engine is not None:
            self.engine.__exit__(*exc)

    def __call__(self, Z: np.ndarray, cands: Candidates) -> np.ndarray:
        if self.engine is None or len(Z) < 2:
            return scores(self.loop, cands)
        chunks = np.array_split(Z, min(self.parts, len(Z)))
        out: list[np.ndarray] = [np.empty(0)] * len(chunks)
        items = [(self.loop, self.space, c) for c in chunks]
        for res in self.engine.map(evaluate_chunk, items, batch_size=1):
            if res.error is not None:
                raise StlplanError(f"a falsification batch failed on the engine: {res.error}")
            out[res.index] = np.asarray(res.value, float)
        return np.concatenate(out)


def robustness_figure(result: Falsification) -> bytes:
    """Draw the robustness of every simulation and the best so far (PNG bytes).

    Dots for each simulation, a line for the best so far, against the number of
    simulations, with the zero line (below it: violated).

    Parameters
    ----------
    result : Falsification
        The result drawn.

    Returns
    -------
    bytes
        The PNG image.
    """
    from stlplan.plot import png, pyplot
    plt = pyplot()
    rho = np.asarray(result.robustness_history, float)
    n = np.arange(1, len(rho) + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(n, rho, ".", color="tab:grey", alpha=0.6, label="each simulation")
    ax.plot(n, np.minimum.accumulate(rho), color="tab:red", label="best so far")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("simulations")
    ax.set_ylabel("robustness (original formula)")
    ax.set_title(f"{result.loop.mission.name}: {result.optimizer}, {result.verdict()}",
                 fontsize=9)
    ax.legend(fontsize=8)
    return png(fig)


def replay_options(path: str, options: TrackOptions, plan: Plan,
                   mission: Mission | None = None) -> TrackOptions:
    """Return ``options`` of ``stlplan track`` with the input recorded in found.json.

    ``path`` is a found.json of schema ``stlplan.falsification/1``: its disturbance
    signal, initial offset, plant parameters and gains. The tracking options that define
    the loop (``LOOP_FIELDS``; the seed only with noise) must be those the falsifier ran
    with, or the replay would not be the execution it judged.

    Parameters
    ----------
    path : str
        The found.json file.
    options : TrackOptions
        The command's tracking options.
    plan : Plan
        The plan to track: its mission name and agents must be the file's.
    mission : Mission, optional
        The mission, checked against the file's fingerprint.

    Returns
    -------
    TrackOptions
        ``options`` with the recorded input.

    Raises
    ------
    StlplanError
        On a malformed file, a loop option that differs from the recorded one (naming
        it), another mission or other agents, or ``--disturbance``/``--heading``/
        ``--replan`` given too.
    """
    from stlplan.control.simulate import DisturbanceSignal
    from stlplan.control.track import _default_plant
    from stlplan.io import read_json
    body = read_json(path, SCHEMA)
    try:
        loop, dist, off = body["loop"], body["disturbance"], body["initial_offset"]
        if body["mission"] != plan.mission or (
                mission is not None and body["fingerprint"] != _fingerprint(mission)):
            raise StlplanError(f"{path}: found for mission {body['mission']!r}, not for this "
                               "mission (name or fingerprint differs)")
        agents = tuple(tr.agent for tr in plan.trajectories)
        if tuple(dist["agents"]) != agents:
            raise StlplanError(f"{path}: its agents {dist['agents']} are not the plan's "
                               f"{list(agents)}")
        signal = DisturbanceSignal(np.asarray(dist["values"], float)[None], float(dist["t0"]),
                                   float(dist["duration"]), float(dist["bound"]),
                                   str(dist["kind"]))
        offset = np.asarray(off["values"], float)
        given = {k: getattr(options, k) for k in LOOP_FIELDS} | {"gains": dict(options.gains)}
        given["plant"] = given["plant"] or _default_plant(plan, mission)
        for key, value in given.items():
            if key == "seed" and not loop["noise"]:
                continue
            if loop[key] != value:
                raise StlplanError(f"{path} was found with {key} {loop[key]!r}; this track "
                                   f"has {value!r}: give the same tracking options to replay")
        params = {**loop["plant_params"], **body["plant_params"]}
        gains = {**loop["gains"], **body["gains"]}
        _check_replay_shapes(path, given["plant"], params, agents, signal, int(dist["pieces"]),
                             list(off["states"]), offset)
    except (KeyError, TypeError, ValueError) as exc:
        raise StlplanError(f"{path}: malformed falsification result ({exc!r})") from None
    if options.disturbance:
        raise StlplanError("--disturbance-file replaces --disturbance: give one of them")
    if options.heading is not None or options.replan:
        raise StlplanError("--disturbance-file replays the loop as falsified: without "
                           "--heading or --replan")
    return replace(options, plant_params=params, gains=gains, disturbance_signal=signal,
                   initial_offset=offset)


def _check_replay_shapes(path: str, plant_name: str, params: dict, agents: tuple[str, ...],
                         signal, pieces: int, states: list[str], offset: np.ndarray) -> None:
    """Refuse a found.json whose disturbance or offset does not fit the replayed plant.

    The disturbance values must be (agents, knots, the plant's disturbed states) with
    ``pieces`` pieces, the initial offset (agents, the plant's states) named by its
    states, or the replay would fail inside the simulation or not be the input found.
    """
    from stlplan.control.plants import make_plant
    plant = make_plant(plant_name, **params)
    dim = len(plant.disturbed)
    v = signal.values
    if v.shape[1] != len(agents) or v.shape[3] != dim:
        raise StlplanError(f"{path}: disturbance.values has {v.shape[1]} agent(s) of "
                           f"{v.shape[3]} component(s); the {plant_name} plant of the plan's "
                           f"{len(agents)} agent(s) is disturbed in {dim} state(s) "
                           f"({', '.join(plant.state_names[i] for i in plant.disturbed)})")
    if pieces != signal.pieces:
        raise StlplanError(f"{path}: disturbance.pieces is {pieces}, but its values have "
                           f"{signal.pieces} piece(s) ({signal.kind})")
    if states != list(plant.state_names) or offset.shape != (len(agents), plant.n):
        raise StlplanError(f"{path}: initial_offset must name the {plant_name} plant's "
                           f"states {', '.join(plant.state_names)} and give them for each of "
                           f"the {len(agents)} agent(s); it has states {', '.join(states)} "
                           f"and values of shape {offset.shape}")


def _check_pieces(flag: str, pieces: int, steps: int, what: str) -> None:
    """Refuse more pieces than ``steps`` (each piece lasts at least one step)."""
    if pieces > max(1, steps):
        raise StlplanError(f"{flag} {pieces}: more pieces than the {max(1, steps)} {what} "
                           "(each piece must last at least one step)")


def _fingerprint(mission) -> str:
    from stlplan.mission.fingerprint import fingerprint
    return fingerprint(mission)


@dataclass(frozen=True)
class Replay:
    """A candidate executed again by a loop without an Execution.

    ``VerifyLoop``; ``CoopLoop``, with the coordination result in ``result``.

    Parameters
    ----------
    robustness : float or None
        The re-executed run's robustness (None: not judged).
    interrupted : bool, default False
        Ctrl-C stopped the run.
    result : object, optional
        The coordination result (CoopLoop).
    """

    robustness: float | None
    interrupted: bool = False
    result: object = None


@dataclass
class CoopLoop:
    """The closed loop of ``stlplan coordinate``, as a falsification target.

    ``plan`` of the cooperative ``mission`` is coordinated over its network
    (``control.coordination.coordinate``, the very function the command runs) under the
    candidate's disturbance signal (m/s^2 on double integrators, m/s on single
    integrators), drop-out schedule and start delays. Its robustness is that of the
    mission formula on the executed trajectories, by the monitor, over the horizon
    (``CoordinationResult.robustness``). Each candidate is one simulation (no
    vectorised batch).

    Parameters
    ----------
    plan : Plan
        The plan, with planar paths for every agent.
    mission : Mission
        The cooperative mission (it must have a ``network`` block).
    seed : int, default 0
        Seed of the network's random drop-outs.
    trigger : float, optional
        Event-triggered broadcast threshold (None: periodic broadcast).

    Raises
    ------
    StlplanError
        If the mission has no network or the plan has no planar paths.
    """

    plan: Plan
    mission: Mission
    seed: int = 0
    trigger: float | None = None

    def __post_init__(self) -> None:
        from stlplan.control.coordination import plan_paths
        if self.mission.network is None:
            raise StlplanError(f"mission {self.mission.name} has no `network` block: "
                               "falsify tracks it as `stlplan track` does (no --dropouts)")
        plan_paths(self.plan)                              # planar paths, or a StlplanError
        self.agents = tuple(a.name for a in self.mission.agents)

    def space(self, bound: float | dict | tuple, pieces: int = 4, kind: str = "constant",
              dropouts: int = 0, max_down: float | None = None,
              start_delay: float = 0.0) -> SearchSpace:
        """Build the search space: disturbances, drop-outs and start delays of the network.

        Parameters
        ----------
        bound : float, dict or tuple
            Disturbance bound over [0, horizon] per agent (2 components, bounded as
            ``coordinate`` bounds it: ``coordination.disturbance_bounds``).
        pieces : int, default 4
            Pieces of the disturbance signal.
        kind : str, default "constant"
            The signal's shape on each piece.
        dropouts : int, default 0
            Per link, the horizon in this many pieces, each with one drop-out.
        max_down : float, optional
            Longest drop-out (time units) from a piece's start (default: the whole piece).
        start_delay : float, default 0.0
            Largest start delay (time units) per agent.

        Returns
        -------
        SearchSpace
            The space ``falsify`` searches.
        """
        from stlplan.control.coordination import disturbance_bounds
        from stlplan.control.network import network_links
        assert self.mission.network is not None          # checked in __post_init__
        h = float(self.mission.horizon)
        for flag, k in (("--pieces", pieces), ("--dropouts", dropouts)):
            _check_pieces(flag, k, self.mission.steps, "time steps of the mission")
        radius, axes = disturbance_bounds(self.mission, bound)
        return SearchSpace(self.agents, ("x", "y"), 2, radius, 0.0, h, pieces, kind,
                           links=network_links(self.mission.network), dropouts=dropouts,
                           max_down=h if max_down is None else max_down,
                           start_delay=start_delay, axes=axes)

    def coordinate(self, cands: Candidates, i: int):
        """Candidate ``i`` coordinated: the ``CoordinationResult``.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.
        i : int
            The candidate's index, 0..N-1.

        Returns
        -------
        CoordinationResult
            The result of ``control.coordination.coordinate`` under the candidate's
            disturbance, drop-outs and start delays (a delay d starts the agent's virtual
            time at -d).
        """
        from stlplan.control.coordination import coordinate
        signal, _ = cands.one(i)
        delays = np.zeros(len(self.agents)) if cands.delays is None else cands.delays[i]
        return coordinate(self.mission, self.plan, seed=self.seed, trigger=self.trigger,
                          gamma0=-np.asarray(delays, float),
                          disturbance_signal=signal if signal.bound > 0 else None,
                          dropouts=cands.dropouts[i] if cands.dropouts else ())

    def execute(self, cands: Candidates, i: int) -> Replay:
        """Coordinate candidate ``i`` again, as ``stlplan coordinate`` does: a Replay.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.
        i : int
            The candidate's index, 0..N-1.

        Returns
        -------
        Replay
            Its robustness, whether it was interrupted, and the coordination result.
        """
        r = self.coordinate(cands, i)
        return Replay(r.robustness, r.interrupted, r)

    def robustness(self, cands: Candidates) -> np.ndarray:
        """Return the monitored robustness of every candidate's coordinated run, (N,).

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N,)
            Column 0 of :meth:`scores` (NaN where a run has no robustness).
        """
        return self.scores(cands)[:, 0]

    def scores(self, cands: Candidates) -> np.ndarray:
        """Return (N, 2): the formula's robustness, and the guide the search follows.

        The guide is the smallest requirement robustness relative to its nominal value,
        min_r rho_r / |rho_r(nominal)| (nominal: no disturbance, drop-out or delay). The
        formula is the conjunction of the requirements, so the guide is negative exactly
        when some requirement, hence the formula, is violated; but it also moves while the
        requirement with the least margin (a deadline kept whatever the network does) hides
        what the search changes in the others.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N, 2)
            The robustness and the guide per candidate (NaN where not defined).

        Raises
        ------
        KeyboardInterrupt
            When a coordination run was interrupted (Ctrl-C).
        """
        out = np.full((len(cands), 2), np.nan)
        scale = self._scale()
        for i in range(len(cands)):
            r = self.coordinate(cands, i)
            if r.interrupted:       # coordinate kept a Ctrl-C's partial run: stop the search
                raise KeyboardInterrupt
            rel = [rho / scale.get(name, 1.0) for name, rho in r.requirements]
            out[i] = (_rho(Replay(r.robustness)),
                      min(rel) if rel and r.robustness is not None else np.nan)
        return out

    def _scale(self) -> dict[str, float]:
        """|nominal robustness| of each requirement (1 where it is 0 or not finite)."""
        if getattr(self, "_nominal", None) is None:
            from stlplan.control.coordination import coordinate
            r = coordinate(self.mission, self.plan, seed=self.seed, trigger=self.trigger)
            self._nominal = {n: abs(v) if np.isfinite(v) and v != 0 else 1.0
                             for n, v in r.requirements}
        return self._nominal

    def record(self, best: Candidates) -> dict:
        """Return found.json's input part (schema ``COOP_SCHEMA``) for candidate 0.

        The plan itself, the loop, the disturbance knots, the drop-outs and start delays.

        Parameters
        ----------
        best : Candidates
            The best candidate, at index 0.

        Returns
        -------
        dict
            The JSON-able body: schema, mission, fingerprint, loop, disturbance,
            dropouts, start_delays and plan.
        """
        import json
        s, c = best.signal, best.candidate(0)
        return {"schema": COOP_SCHEMA, "mission": self.mission.name,
                "fingerprint": _fingerprint(self.mission),
                "loop": {"seed": self.seed, "trigger": self.trigger},
                "disturbance": {"kind": s.kind, "pieces": s.pieces, "t0": s.t0,
                                "duration": s.duration, "bound": s.bound,
                                "agents": list(self.agents), "values": c.knots.tolist()},
                "dropouts": [{"link": [a, b], "start": t0, "end": t1}
                             for a, b, t0, t1 in (best.dropouts[0] if best.dropouts else ())],
                "start_delays": dict(zip(self.agents, [0.0] * len(self.agents)
                                         if best.delays is None else best.delays[0].tolist(),
                                         strict=True)),
                "plan": json.loads(self.plan.to_json())}


def read_coop_replay(path: str, mission: Mission) -> tuple[CoopLoop, Candidates]:
    """Read the loop and the input recorded in a cooperative found.json (``COOP_SCHEMA``).

    Parameters
    ----------
    path : str
        The found.json file.
    mission : Mission
        The mission, checked against the file's name and fingerprint.

    Returns
    -------
    CoopLoop
        The loop as recorded (plan, seed, trigger).
    Candidates
        The recorded input, one candidate.

    Raises
    ------
    StlplanError
        On a file of another schema or mission, other agents, or malformed content.
    """
    import json

    from stlplan.control.simulate import DisturbanceSignal
    from stlplan.io import read_json
    from stlplan.results import Plan
    body = read_json(path, (SCHEMA, COOP_SCHEMA))
    if body["schema"] != COOP_SCHEMA:
        raise StlplanError(f"{path}: not a falsification of a cooperative mission (expected "
                           f"schema {COOP_SCHEMA!r}) (a track falsification: replay it with "
                           "`stlplan track SPEC --plan PLAN --disturbance-file`)")
    try:
        if body["mission"] != mission.name or body["fingerprint"] != _fingerprint(mission):
            raise StlplanError(f"{path}: found for mission {body['mission']!r}, not for this "
                               "mission (name or fingerprint differs)")
        plan = Plan.from_json(json.dumps(body["plan"]), f"{path}: plan")
        from stlplan.mission.fingerprint import check_plan_matches
        check_plan_matches(mission, plan, f"{path}: its plan", "the spec")
        trigger = body["loop"]["trigger"]
        if trigger is not None and not float(trigger) > 0:
            raise StlplanError(f"{path}: loop.trigger must be a threshold > 0 or null, got "
                               f"{trigger!r}")
        loop = CoopLoop(plan, mission, int(body["loop"]["seed"]), body["loop"]["trigger"])
        dist = body["disturbance"]
        if list(dist["agents"]) != list(loop.agents):
            raise StlplanError(f"{path}: its agents {dist['agents']} are not the mission's "
                               f"{list(loop.agents)}")
        signal = DisturbanceSignal(np.asarray(dist["values"], float)[None], float(dist["t0"]),
                                   float(dist["duration"]), float(dist["bound"]),
                                   str(dist["kind"]))
        if int(dist["pieces"]) != signal.pieces:
            raise StlplanError(f"{path}: disturbance.pieces is {dist['pieces']}, but its "
                               f"values have {signal.pieces} piece(s) ({signal.kind})")
        drops = tuple((str(d["link"][0]), str(d["link"][1]), float(d["start"]), float(d["end"]))
                      for d in body["dropouts"])
        for i, (a, b, t0, t1) in enumerate(drops):
            if not t0 <= t1:
                raise StlplanError(f"{path}: dropouts[{i}] (link {a} - {b}) ends at {t1:g} "
                                   f"before it starts at {t0:g}")
        if set(body["start_delays"]) != set(loop.agents):
            raise StlplanError(f"{path}: start_delays names {sorted(body['start_delays'])}; "
                               f"the mission's agents are {list(loop.agents)}")
        delays = np.array([[float(body["start_delays"][a]) for a in loop.agents]])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise StlplanError(f"{path}: malformed falsification result ({exc!r})") from None
    return loop, Candidates(signal, np.zeros((1, len(loop.agents), 2)), ({},), ({},),
                            (drops,), delays)


class VerifyLoop:
    """The closed loop ``stlplan verify`` analyses, as a falsification target (Python API).

    Linear models: the plan's ZOH-discretised model tracked by u = u_ref - K (x - x_ref)
    with verify's gain K (LQR, or ``gains``), the actuator clipped at the input bounds,
    an input disturbance held over each plan step and an initial-state error
    (``reach.simulate_errors`` with given rather than drawn values; no sensor noise). The
    "robustness" is the smallest signed clearance (metres) of the vehicle's disc
    (``size``) from every obstacle at the plan's samples -- what ``verify
    --samples-only`` bounds -- so on a tube verify proves safe it is never negative. The
    search space's disturbance is verify's box: |d_i| <= ``bound`` (input units).

    Parameters
    ----------
    plan : Plan
        The plan (agents with linear models).
    mission : Mission
        Its mission (fixed obstacles only).
    gains : array_like, optional
        The feedback gain K; None: verify's LQR gain.

    Raises
    ------
    StlplanError
        On moving or time-windowed obstacles, or an agent that is not a linear model.
    """

    def __init__(self, plan: Plan, mission: Mission, gains=None) -> None:
        from stlplan.verify.reach import closed_loop
        from stlplan.verify.tubes import UncertaintySpec, agent_model, input_box, verify_plan
        self.plan, self.mission = plan, mission
        if any(r.velocity or r.closed for r in mission.obstacles):
            raise StlplanError("VerifyLoop takes fixed obstacles only (no moving or "
                               "time-windowed ones)")
        v = verify_plan(mission, plan, UncertaintySpec(), gains, intersample=False)
        self.agents = tuple(t.agent for t in v.tubes)
        self.models, self.K, self.box = [], [], []
        for t in v.tubes:
            agent = mission.agent(t.agent)
            if t.loop is not None:
                raise StlplanError("VerifyLoop takes linear models only (not the unicycle)")
            self.models.append(agent_model(agent, mission.dt)[1])
            self.K.append(t.gain)
            self.box.append(input_box(agent)[:2])
        self.Phi = [closed_loop(m, k) for m, k in zip(self.models, self.K, strict=True)]
        self.states = mission.agent(self.agents[0]).states

    def space(self, bound: float, initial: float = 0.0) -> SearchSpace:
        """Build the search space: one disturbance value per plan step, initial errors.

        Parameters
        ----------
        bound : float
            Disturbance bound |d_i| <= ``bound`` (input units).
        initial : float, default 0.0
            Largest initial error (state units) in every state.

        Returns
        -------
        SearchSpace
            The space ``falsify`` searches.
        """
        traj = self.plan.trajectories[0]
        steps = len(traj.times) - 1
        return SearchSpace(self.agents, self.states, self.models[0].B.shape[1], bound,
                           float(traj.times[0]), float(traj.times[-1] - traj.times[0]),
                           steps, "constant", tuple((s, initial) for s in self.states),
                           norm="box")

    def positions(self, cands: Candidates) -> np.ndarray:
        """(N, agents, samples, 2) positions of every candidate's closed loop.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N, agents, samples, 2)
            The planar positions at the plan's samples, in metres.
        """
        out = []
        for a, traj in enumerate(self.plan.trajectories):
            model, K, (lo, hi) = self.models[a], self.K[a], self.box[a]
            Ad, Bd = self.Phi[a] + model.B @ K, model.B
            e = cands.offsets[:, a].copy()
            errs = [e]
            for k, t in enumerate(traj.times[:-1]):
                du = -e @ K.T
                if len(traj.inputs):
                    du = np.clip(traj.inputs[k] + du, lo, hi) - traj.inputs[k]
                e = e @ Ad.T + (du + cands.signal.at(float(t))[:, a]) @ Bd.T
                errs.append(e)
            ix, iy = traj.state_names.index("x"), traj.state_names.index("y")
            E = np.stack(errs, axis=1)
            out.append(np.stack([traj.states[:, ix] + E[..., ix],
                                 traj.states[:, iy] + E[..., iy]], axis=-1))
        return np.stack(out, axis=1)

    def robustness(self, cands: Candidates) -> np.ndarray:
        """Return each candidate's smallest signed clearance (metres) from the obstacles, (N,).

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.

        Returns
        -------
        numpy.ndarray, shape (N,)
            Over agents, obstacles and samples, the smallest distance to an obstacle's
            boundary (negative inside it) minus the agent's size; +inf without obstacles.
        """
        import shapely
        P = self.positions(cands)
        out = np.full(len(cands), np.inf)
        for a, name in enumerate(self.agents):
            size = self.mission.agent(name).size
            pts = shapely.points(P[:, a, :, 0], P[:, a, :, 1])
            for obs in self.mission.obstacles:
                if obs.shape.kind == "circle":      # exact, not the polygon's chords
                    cx, cy, r = obs.shape.data
                    signed = np.hypot(P[:, a, :, 0] - cx, P[:, a, :, 1] - cy) - r - size
                else:
                    poly = obs.shape.polygon
                    d = shapely.distance(pts, poly.boundary)
                    signed = np.where(shapely.contains_xy(poly, P[:, a, :, 0], P[:, a, :, 1]),
                                      -d, d) - size
                out = np.minimum(out, signed.min(axis=1))
        return out

    def execute(self, cands: Candidates, i: int) -> Replay:
        """Simulate candidate ``i`` again on its own: a Replay with its clearance.

        Parameters
        ----------
        cands : Candidates
            The decoded batch of N candidates.
        i : int
            The candidate's index, 0..N-1.

        Returns
        -------
        Replay
            Its clearance, in metres, as the robustness.
        """
        signal, offset = cands.one(i)
        one = Candidates(signal, offset[None], ({},), ({},))
        return Replay(float(self.robustness(one)[0]))


#: the closed loops a falsification can search
Loop = TrackLoop | VerifyLoop | CoopLoop
