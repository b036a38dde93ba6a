"""``stlplan follow SPEC``: simulate a mission's path following, then check it.

``stlplan follow SPEC``: simulate a mission's path following (underactuated AUVs,
seed 003), coordinated by its ``coordinate paths`` statement, then check the
mission's requirements with the monitor on the executed run.

The monitor reads the trace of the executed run, sampled every ``time step``: each
agent's states (``a.x``, ``a.y``, ``a.psi``, ``a.u``, ``a.v``, ``a.r``), inputs
(``a.tau_u``, ``a.tau_r``), ``path_error(a)`` (distance to its path, metres, by
geometry), ``tracking_error(a)`` for ``track`` agents (|s_d(t) - s|, metres, s from
the projection of the actual position) and, with ``coordinate paths``,
``coordination_error`` (the spread of the normalised along-path distances).

Exit 0: every requirement holds on the executed run (robustness > 0); 1: one fails;
2: bad input; 3: the run could not be monitored (shorter than the formula's horizon);
130: interrupted (Ctrl-C), the run so far kept and written.
Cheap to import: numpy and the simulation load inside ``run``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from stlplan import cli_types as T

if TYPE_CHECKING:
    import numpy as np

    from stlplan.control.coordinated_paths import Run

#: exit code of each verdict (stlplan.status)
VERDICT_EXIT = {"satisfied": 0, "violated": 1, "unknown": 3, "interrupted": 130}
#: metres: the path-following settling time is when the path error stays below this
SETTLE_PATH = 0.1
#: the coordination settling time is when the coordination error stays below this
SETTLE_COORD = 0.005
SCHEMA = "stlplan.follow/1"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``follow`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The CLI's subparsers (``stlplan.cli``); ``follow`` is added.
    """
    p = sub.add_parser(
        "follow", help="path following and coordinated path following (AUVs)",
        description="Simulate the mission's `path`/`follow`/`track` statements with the "
        "underactuated AUV model and the backstepping path-following controller, "
        "coordinated by `coordinate paths` (leader-follower, formation reference point, "
        "or consensus over the `network`). The verdict is the monitor's on the executed "
        "run. Exit 0 satisfied, 1 violated, 2 bad input, 3 could not be monitored, "
        "130 interrupted.")
    p.add_argument("spec", type=T.input_path, help="mission file (*.stl) with `path` "
                   "statements and agents that `follow` or `track` them")
    p.add_argument("-o", "--output", metavar="OUT.json", type=T.output_path,
                   help="write the run, errors and verdict as JSON")
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="paths and vehicles, path and coordination errors against time")
    from stlplan.cli_args import add_bounds, add_seed, add_trigger
    add_bounds(p, "--disturbance", "a constant water current (m/s) in a seeded direction, "
               "unknown to the controllers: a number is its speed; x=B,y=B its largest "
               "components (the seeded direction's unit vector scaled by them; default 0)")
    add_seed(p, "current's direction, and of drop-outs when the network gives no seed")
    p.add_argument("--duration", type=T.SECONDS, default=None, metavar="T",
                   help="seconds to simulate (default: the mission horizon)")
    add_trigger(p, ("state", "continuous"), None)   # state:E: the path parameter moved by E
    p.add_argument("--delay", action="append", default=[], metavar="AGENT=T",
                   help="consensus: AGENT's broadcasts arrive T seconds late (repeatable)")
    from stlplan.mission.overrides import add_set_argument
    add_set_argument(p)
    p.set_defaults(run=run)


@dataclass
class FollowResult:
    """A path-following run and the monitor's verdict on it.

    Parameters
    ----------
    mission : str
        The mission's name.
    agents : tuple of str
        The vehicles, in the order of every per-agent axis below.
    mode : str
        The coordination: ``"none"``, ``"leader"`` (leader-follower speed adaptation),
        ``"reference"`` (a formation reference point known to all) or ``"consensus"``
        (decentralised, over the mission's network); Xiang, Lapierre and Jouvencel
        (seed 003).
    run : Run
        The simulated states (x, y, psi, u, v, r per vehicle) and inputs (tau_u, tau_r).
    paths : tuple of Path
        Each vehicle's path.
    path_error : numpy.ndarray
        (K, n) distance of each vehicle to its path (m).
    eta : numpy.ndarray
        (K, n) normalised along-path distance of each vehicle (0 at the start, 1 at the
        end of its path).
    coordination_error : numpy.ndarray or None
        (K,) the spread of ``eta`` across the team; None without coordination.
    tracking_error : dict of str to numpy.ndarray
        Agent -> (K,) distance to its path-tracking reference (m), where tracked.
    requirements : list of (str, float)
        Each requirement's name and the monitor's robustness on the run.
    verdict : str
        ``"satisfied"`` when every requirement's robustness is positive, else
        ``"violated"`` (``"unknown"`` until the run is judged).
    notes : tuple of str
        What the run did that a reader should know.
    """

    mission: str
    agents: tuple[str, ...]
    mode: str
    run: Run
    paths: tuple                         #: each agent's Path
    path_error: np.ndarray               #: (K, n) metres
    eta: np.ndarray                      #: (K, n) normalised along-path distance
    coordination_error: np.ndarray | None   #: (K,) or None without coordination
    tracking_error: dict = field(default_factory=dict)   #: agent -> (K,) metres
    requirements: list = field(default_factory=list)     #: [(name, robustness)]
    verdict: str = "unknown"
    notes: tuple[str, ...] = ()

    @property
    def failed(self) -> list:
        """The requirements whose robustness is not positive, as (name, robustness).

        Returns
        -------
        list of (str, float)
            Name and robustness of each failed requirement, in the mission's order.
        """
        return [(n, rho) for n, rho in self.requirements if not rho > 0]

    def settling(self) -> dict:
        """Settling times (s) of the path and coordination errors.

        Settling times (s): path error below SETTLE_PATH m per agent, coordination
        error below SETTLE_COORD (None: not within the run).

        Returns
        -------
        dict
            ``"path"``: agent -> settling time (s or None); with coordination also
            ``"coordination"``: its settling time (s or None).
        """
        from stlplan.control.coordinated_paths import settling_time
        t = self.run.times
        out: dict[str, object] = {"path": {a: settling_time(t, self.path_error[:, i], SETTLE_PATH)
                        for i, a in enumerate(self.agents)}}
        if self.coordination_error is not None:
            out["coordination"] = settling_time(t, self.coordination_error, SETTLE_COORD)
        return out

    def to_json(self) -> str:
        """Return the result as strict JSON (``to_dict``).

        Returns
        -------
        str
            The run, errors, settling times and verdict (schema ``SCHEMA``).
        """
        from stlplan.io import dumps_json
        r = self.run
        body = {
            "schema": SCHEMA, "mission": self.mission, "mode": self.mode,
            "verdict": self.verdict, "interrupted": r.interrupted, "notes": list(self.notes),
            "requirements": [{"name": n, "robustness": rho} for n, rho in self.requirements],
            "settling": self.settling(), "messages": r.messages,
            "times": r.times.tolist(),
            "paths": {a: p.describe() for a, p in zip(self.agents, self.paths, strict=True)},
            "agents": {a: {"states": r.states[:, i].tolist(), "inputs": r.inputs[:, i].tolist(),
                           "s": r.s[:, i].tolist(), "path_error": self.path_error[:, i].tolist(),
                           "eta": self.eta[:, i].tolist(), "lyapunov": r.V[:, i].tolist()}
                       for i, a in enumerate(self.agents)},
        }
        if self.coordination_error is not None:
            body["coordination_error"] = self.coordination_error.tolist()
        body["tracking_error"] = {a: e.tolist() for a, e in self.tracking_error.items()}
        return dumps_json(body)


def vehicles_of(mission):
    """Return the mission's path followers as ``coordinated_paths.Vehicle``s.

    The mission's path followers as ``coordinated_paths.Vehicle``s (declaration
    order); StlplanError if an agent follows no path.

    Parameters
    ----------
    mission : Mission
        A mission with a ``follow`` block.

    Returns
    -------
    list of Vehicle
        One per agent: path, start state, speed (m/s), AUV parameters, offset.

    Raises
    ------
    StlplanError
        The mission has no path following, or some agent follows no path.
    """
    from stlplan.control.coordinated_paths import Vehicle
    from stlplan.dynamics.auv import STATES, AUVParams
    from stlplan.errors import StlplanError

    f = mission.following
    if f is None or not f.assignments:
        raise StlplanError(f"mission {mission.name} has no path following",
                           hint="path P = line((0, 0), (50, 0)) and, in an auv agent's "
                                "block, follow P at 1.5")
    out = []
    for a in mission.agents:
        job = f.assignments.get(a.name)
        if job is None:
            raise StlplanError(f"agent {a.name} follows no path: `stlplan follow` simulates "
                               "teams in which every agent follows or tracks a path")
        out.append(Vehicle(a.name, f.paths[job.path], tuple(a.start[k] for k in STATES),
                           job.speed, AUVParams.of(a.params), job.track, job.s0,
                           f.offsets.get(a.name, 0.0)))
    return out


def follow_mission(mission, *, duration: float | None = None,
                   disturbance: float | dict | tuple = 0.0,
                   seed: int = 0, trigger: float | None = None,
                   delays: dict[str, float] | None = None) -> FollowResult:
    """Simulate ``mission``'s path following and monitor its requirements on the run.

    The Python API of ``stlplan follow``: underactuated AUVs (or unicycles) follow
    their paths in the Serret-Frenet frame, coordinated as the mission's ``follow``
    block says (Xiang, Lapierre and Jouvencel, seed 003).

    Parameters
    ----------
    mission : Mission
        A mission with a ``follow`` block.
    duration : float, optional
        Simulated time (s); default the mission's horizon.
    disturbance : float or dict or tuple, default 0.0
        A constant current (m/s) in a direction drawn from ``seed``: a number is its
        speed; ``{"x": B, "y": B}`` (``"AGENT.x"`` for one vehicle) the half-axes that
        scale the direction (``cli_types.ellipsoid``).
    seed : int, default 0
        Seeds the current's direction and a randomised network.
    trigger : float, optional
        Event-trigger threshold of the consensus mode's broadcasts (normalised
        along-path distance); None broadcasts every step.
    delays : dict of str to float, optional
        Per-agent communication delay (s) of the consensus mode; default the network's.

    Returns
    -------
    FollowResult
        The run, its derived signals and the monitor's verdict.

    Raises
    ------
    StlplanError
        A ``disturbance`` name that is not a component or agent, or a mission without
        requirements (nothing to judge the run against; the loader refuses one too).
    """
    from stlplan.cli_types import ellipsoid
    from stlplan.control import coordinated_paths as cp
    from stlplan.control.network import mission_topology
    from stlplan.errors import StlplanError

    if not mission.requirements:
        raise StlplanError(f"mission {mission.name} has no `require` statement: nothing to "
                           "judge the run against")
    vehicles = vehicles_of(mission)
    f = mission.following
    names = tuple(v.name for v in vehicles)
    speed, axes = ellipsoid(disturbance, names, ("x", "y"), "--disturbance",
                            "current's components (the auv's x', y')")
    current = cp.current_of(speed, len(vehicles), seed) if speed else None
    if current is not None and axes is not None:
        current = current * axes / speed
    duration = mission.horizon if duration is None else duration
    steps = round(duration / mission.dt)
    if steps > cp.MAX_STEPS:               # before the topology is realised for them
        raise StlplanError(f"the duration {duration:g} s is {steps:.3g} time steps of "
                           f"{mission.dt:g} s; at most {cp.MAX_STEPS:.0e} are simulated")
    comms = None
    if f.mode == "consensus":
        top = mission_topology(mission, steps + 1, seed if mission.network.seed == 0 else None)
        comms = cp.Comms(top.at, tuple((delays or {}).get(n, mission.network.delay)
                                       for n in names), trigger)
    run = cp.simulate(vehicles, steps * mission.dt, mission.dt,
                      cp.Coordination(f.mode, f.leader, f.gain), comms=comms,
                      current=current)
    return _judge(mission, vehicles, run, f.mode)


def _judge(mission, vehicles, run, mode: str) -> FollowResult:
    """Judge the executed run: its derived signals (by geometry) and the monitor's verdict."""
    import numpy as np

    from stlplan.control import coordinated_paths as cp
    from stlplan.errors import TraceError
    from stlplan.logic.robustness import robustness
    from stlplan.logic.trace import Trace

    paths = [v.path for v in vehicles]
    names = tuple(v.name for v in vehicles)
    perr = cp.path_errors(run, paths)
    eta = cp.along_path(run, paths, [v.offset for v in vehicles])
    cols = {}
    tracking = {}
    for i, v in enumerate(vehicles):
        for j, k in enumerate(("x", "y", "psi", "u", "v", "r")):
            cols[f"{v.name}.{k}"] = run.states[:, i, j]
        cols[f"{v.name}.tau_u"], cols[f"{v.name}.tau_r"] = run.inputs[:, i, 0], run.inputs[:, i, 1]
        cols[f"{v.name}.path_error"] = perr[:, i]
        if v.track:
            s_real = (eta[:, i] + v.offset) * v.path.length
            tracking[v.name] = np.abs(v.s0 + v.speed * run.times - s_real)
            cols[f"{v.name}.tracking_error"] = tracking[v.name]
    coord = cp.coordination_error(eta) if mode != "none" else None
    if coord is not None:
        cols["coordination_error"] = coord
    trace = Trace(run.times.copy(), cols, mission.dt)
    result = FollowResult(mission.name, names, mode, run, tuple(paths), perr, eta, coord,
                          tracking)
    notes = []
    try:
        result.requirements = [(r.name, robustness(r.formula, trace, mission.regions))
                               for r in mission.requirements]
    except TraceError as e:
        notes.append(f"the run cannot be monitored: {e.message}")
    if run.diverged:
        notes.append(f"the simulation diverged after t = {run.times[-1]:g} s (cut there)")
    if run.interrupted:
        result.verdict = "interrupted"
        notes.append(f"interrupted (Ctrl-C) at t = {run.times[-1]:g} s: the run so far kept")
    elif result.requirements:
        result.verdict = "violated" if result.failed else "satisfied"
    result.notes = tuple(notes)
    return result


def run(args) -> int:
    """Run ``stlplan follow``; return the exit code of the verdict.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``follow`` arguments.

    Returns
    -------
    int
        The exit code: 0 satisfied, 1 violated, 3 not monitored, 130 interrupted.

    Raises
    ------
    StlplanError
        A bad SPEC or ``--set``, a bad ``--delay`` or ``--disturbance``, a ``--duration``
        shorter than one time step, or a mission without path following.
    """
    from stlplan.errors import StlplanError
    from stlplan.io import write_atomic
    from stlplan.mission.loader import load_mission
    from stlplan.status import EXIT_INTERRUPTED

    from stlplan.mission.overrides import overrides
    mission = load_mission(args.spec, overrides(args))
    delays = T.agent_times(args.delay, [a.name for a in mission.agents], "--delay", lo=0.0)
    if args.duration is not None and round(args.duration / mission.dt) < 1:
        raise StlplanError(f"--duration {args.duration:g}: shorter than one time step "
                           f"({mission.dt:g} s)")
    print(f"mission    {mission.name}  ({args.spec})")
    try:
        r = follow_mission(mission, duration=args.duration, disturbance=args.disturbance,
                           seed=args.seed, trigger=args.trigger, delays=delays)
    except KeyboardInterrupt:
        print("verdict    interrupted (Ctrl-C) before the first sample; nothing to keep")
        return EXIT_INTERRUPTED
    print_result(r)
    if args.output:
        write_atomic(args.output, r.to_json(), (args.spec,))
    if args.plot:
        from stlplan.control.follow_plot import follow_figure
        write_atomic(args.plot, follow_figure(r), (args.spec,))
    return VERDICT_EXIT[r.verdict]


def print_result(r: FollowResult) -> None:
    """Print the result's lines, ending with the verdict and why.

    Parameters
    ----------
    r : FollowResult
        The judged run.
    """
    run = r.run
    st = r.settling()
    print(f"coordinate {r.mode}" + (f", {run.messages} messages" if r.mode == "consensus"
                                    else ""))
    for i, a in enumerate(r.agents):
        t = st["path"][a]
        print(f"agent      {a}: path error final {r.path_error[-1, i]:.3g} m, max "
              f"{r.path_error[:, i].max():.3g} m, below {SETTLE_PATH:g} m from "
              f"{'never' if t is None else f'{t:g} s'}")
    if r.coordination_error is not None:
        t = st["coordination"]
        print(f"coordinate error final {r.coordination_error[-1]:.3g}, max "
              f"{r.coordination_error.max():.3g} (normalised), below {SETTLE_COORD:g} from "
              f"{'never' if t is None else f'{t:g} s'}")
    for a, e in r.tracking_error.items():
        print(f"track      {a}: along-path error final {e[-1]:.3g} m, max {e.max():.3g} m")
    from stlplan.control.report_lines import failures, monitor_lines, verdict_line
    on = "the executed run"
    print("\n".join(monitor_lines(r.requirements, r.notes, on)))
    why = {"satisfied": "", "unknown": ": the requirements could not be evaluated",
           "interrupted": " (Ctrl-C): the run so far is kept",
           "violated": failures(r.failed, on)}
    print(verdict_line(r.verdict, why, tuple(why)))
