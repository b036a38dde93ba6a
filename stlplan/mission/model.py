"""The Mission: plain frozen data that every backend and command reads."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Mapping

from stlplan.dynamics.models import ParamValue, Signature
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.dialect import Dialect
from stlplan.mission.geometry import Region, Shape
from stlplan.source import Loc

#: the largest magnitude of a number in a mission (a coordinate, length, speed, start value,
#: bound, gain, objective weight or formula constant; m, time units): what a plan file may
#: hold (``stlplan.results.SAMPLE_LIMIT``), and small enough for the MILP's big-M rows
MAGNITUDE = 1e9


@dataclass(frozen=True)
class Bound:
    """``lo <= sum(coef * name) <= hi`` on an agent's inputs or states (inf: no bound)."""

    terms: tuple[tuple[float, str], ...]
    lo: float = -math.inf
    hi: float = math.inf
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Agent:
    """A vehicle: its dynamics model, initial state, bounds and radius (metres)."""

    name: str
    model: str
    params: Mapping[str, ParamValue]
    signature: Signature
    start: Mapping[str, float]
    input_bounds: tuple[Bound, ...] = ()
    state_bounds: tuple[Bound, ...] = ()
    size: float = 0.0
    loc: Loc | None = field(default=None, compare=False, repr=False)

    @property
    def states(self) -> tuple[str, ...]:
        """The state names of the agent's model.

        Returns
        -------
        tuple of str
            The state names, in the model's order (e.g. ``("x", "y")``).
        """
        return self.signature.states

    @property
    def inputs(self) -> tuple[str, ...]:
        """The input names of the agent's model.

        Returns
        -------
        tuple of str
            The input names, in the model's order.
        """
        return self.signature.inputs


@dataclass(frozen=True)
class Requirement:
    """One ``require`` line: a name and its resolved formula.

    The name is what an infeasibility report points at; the formula has every name
    resolved against the mission (agents made explicit).
    """

    name: str
    formula: ast.Formula
    loc: Loc | None = field(default=None, compare=False, repr=False)


OBJECTIVE_TERMS = ("effort", "time", "robustness")


@dataclass(frozen=True)
class Objective:
    """A weighted sum to minimise: ``((weight, term), ...)``.

    Each term is in ``OBJECTIVE_TERMS``; ``maximize robustness`` is
    ``((-1.0, "robustness"),)``.
    ``sense`` and ``written`` keep how the user wrote it, for printing.
    """

    terms: tuple[tuple[float, str], ...] = ()
    sense: str = "minimize"
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def weight(self, term: str) -> float:
        """Return the total weight of ``term`` (0 when absent).

        Parameters
        ----------
        term : str
            One of ``OBJECTIVE_TERMS``.

        Returns
        -------
        float
            The sum of the weights of ``term`` (negative: maximised).
        """
        return sum(w for w, t in self.terms if t == term)


Edge = tuple[str, str]


@dataclass(frozen=True)
class Coordination:
    """How arrivals are timed (the ``coordinate`` statement).

    ``arrival`` is ``"simultaneous"`` or ``"intervals"`` (agent k, in declaration order, arrives
    ``interval`` time units after agent k-1); ``leader`` (or None) runs the
    leader-follower law at the pace ``pace`` (virtual time units per time unit).
    """

    arrival: str = "simultaneous"
    interval: float = 0.0
    leader: str | None = None
    pace: float = 1.0
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Network:
    """A communication graph among the agents (the ``network`` block), over time.

    ``edges`` are always present; ``schedule`` is ``((t0, edges0), (t1, edges1), ...)``
    with sorted start times (time units): from t_k to t_k+1 the edges of entry k are
    present as well. With ``every`` set, the schedule was written ``switch every T
    among ...`` (t_k = k T) and repeats with period ``every * len(schedule)``; without
    it, the last entry holds to the end. In a directed network an edge ``(a, b)`` means
    b receives a's messages; undirected edges go both ways. Each present edge drops
    out independently at each sample step with probability ``dropout`` (seeded by
    ``seed``). ``window`` (time units) is the T of connectivity in the mean (None:
    the schedule's period, else one step). ``delay`` (seconds) is a uniform
    communication delay: every message arrives that late (formations: the consensus
    couplings use the states of ``delay`` ago, Olfati-Saber and Murray 2004).
    """

    directed: bool
    edges: tuple[Edge, ...] = ()
    schedule: tuple[tuple[float, tuple[Edge, ...]], ...] = ()
    every: float | None = None
    dropout: float = 0.0
    seed: int = 0
    window: float | None = None
    coordination: Coordination = Coordination()
    delay: float = 0.0
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class FormationFrame:
    """The desired motion xi_d(t) = [x, y, theta] of a formation's frame.

    In metres, radians, seconds: ``circle`` moves like a unicycle from ``start`` with heading
    ``heading``, speed ``speed`` and turn rate ``rate`` (negative: clockwise), i.e. on
    a circle of radius speed/|rate|; ``line`` is the same with rate 0; ``waypoints``
    runs through ``points`` at ``speed``, heading along each segment, and stops at the
    last one; ``plan`` follows agent ``agent``'s trajectory in a plan given to the
    command (``stlplan formation --frame-plan``), heading along its velocity, and
    ``allowance`` (metres) is the tracking allowance added to the formation's radius
    when the frame's clearance from the obstacles is judged.
    """

    kind: str
    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 0.0
    rate: float = 0.0
    points: tuple[tuple[float, float], ...] = ()
    agent: str = ""
    allowance: float = 0.0


@dataclass(frozen=True)
class Formation:
    """The ``formation`` block: a virtual structure (stlplan.control.formation).

    ``offsets[a]`` is agent a's place r_aF in the frame (metres); ``leaders`` know the
    desired frame motion ``frame`` (the others estimate it by consensus over the
    ``network``); without leaders the team only agrees on a common frame position
    (leaderless consensus, e.g. rendezvous with the shape ``point``). ``gains``:
    alpha (tracking, 1/s), k (coupling, 1/s), gamma (estimation, 1/s), damping (double
    integrators, 1/s). ``lookahead`` d (metres) is the point ahead of a unicycle that is
    steered (feedback linearisation).
    """

    shape: str
    agents: tuple[str, ...]
    offsets: Mapping[str, tuple[float, float]]
    leaders: tuple[str, ...]
    frame: FormationFrame | None
    gains: Mapping[str, float]
    lookahead: float = 0.15
    size: float = 0.0               #: the named shape's parameter (side, spacing, radius)
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class PathAssignment:
    """An agent's ``follow PATH at V`` or ``track PATH at V from S0``.

    Path following at V m/s, or path tracking of the temporal assignment
    s_d(t) = S0 + V t (metres).
    """

    path: str
    speed: float
    track: bool = False
    s0: float = 0.0
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class PathFollowing:
    """A mission's paths, who follows which, and how they coordinate.

    Paths (``path`` statements: ``stlplan.control.paths.Path`` objects, by name), who
    follows which (``assignments``, by agent), and the ``coordinate paths`` statement:
    ``mode`` is "none", "leader", "reference" (centralised formation reference point)
    or "consensus" (decentralised, over the ``network``); ``offsets`` are the
    normalised along-path offsets o_i (0 when not given); ``gain`` the consensus gain
    k_tau (1/s). See stlplan.control.coordinated_paths.
    """

    paths: Mapping[str, object]
    assignments: Mapping[str, PathAssignment]
    mode: str = "none"
    leader: str | None = None
    offsets: Mapping[str, float] = field(default_factory=dict)
    gain: float = 0.5
    texts: Mapping[str, str] = field(default_factory=dict)   #: each path's canonical text
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Mission:
    """A whole mission file, validated. Times in time units, lengths in metres."""

    name: str
    dialect: Dialect
    dt: float
    horizon: float
    workspace: Shape
    regions: Mapping[str, Region]          # regions and obstacles, by name
    agents: tuple[Agent, ...]
    requirements: tuple[Requirement, ...]
    objective: Objective = Objective()
    options: Mapping[str, str | float] = field(default_factory=dict)
    source: str | None = None
    network: Network | None = None
    formation: Formation | None = None
    following: PathFollowing | None = None    #: paths and path following (AUVs)
    #: the values of the mission's ``param`` declarations (defaults or overrides)
    params: Mapping[str, float] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """The horizon in samples: N = horizon / dt (samples 0..N).

        Returns
        -------
        int
            N, the number of sample steps (``horizon / dt`` rounded; the loader checks that T
            is a multiple of dt).
        """
        return round(self.horizon / self.dt)

    @property
    def formula(self) -> ast.Formula:
        """The conjunction of every requirement.

        Returns
        -------
        stlplan.logic.ast.Formula
            The one requirement's formula, or the ``And`` of all of them.

        Raises
        ------
        StlplanError
            A mission without requirements (built by hand: the loader refuses one), whose
            empty conjunction would make every run "satisfied" with nothing judged.
        """
        if not self.requirements:
            raise StlplanError(f"mission {self.name} has no `require` statement: nothing "
                               "to judge a plan or a run against")
        fs = tuple(r.formula for r in self.requirements)
        return fs[0] if len(fs) == 1 else ast.And(fs)

    @property
    def obstacles(self) -> tuple[Region, ...]:
        """The regions that are obstacles.

        Returns
        -------
        tuple of Region
            The obstacles, in declaration order.
        """
        return tuple(r for r in self.regions.values() if r.obstacle)

    def agent(self, name: str) -> Agent:
        """Return the agent called ``name``; StlplanError naming the mission's agents if none.

        Parameters
        ----------
        name : str
            The agent's name.

        Returns
        -------
        Agent
            The first agent of that name.

        Raises
        ------
        StlplanError
            When the mission has no such agent (the message lists its agents).
        """
        for a in self.agents:
            if a.name == name:
                return a
        from stlplan.errors import StlplanError
        raise StlplanError(f"mission {self.name} has no agent {name!r} (its agents: "
                           f"{', '.join(a.name for a in self.agents) or 'none'})")
