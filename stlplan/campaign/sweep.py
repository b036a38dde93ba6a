"""Running a campaign: the job function, and ``run_campaign`` over the engine.

Issue 19, "Sweeps and Monte Carlo". The job function runs one job through stlplan's
Python API (not a subprocess) and returns one plain row; ``run_campaign`` runs every
job not yet done on the engine and appends each row to the campaign folder as it
arrives.

A row holds what the command would print: the plan's ``status`` (stlplan.status),
``verdict`` (always from an independent check: the monitor on the plan's samples for
``plan``, on the executed trajectory for ``run``/``track``, the tube checker for
``verify``, the coordination result's own monitor for ``coordinate``), ``robustness``
(of that same check), solve/build times, model sizes, updates, deviation, clearance,
arrival spread, and the job's ``seconds``.

``run`` and ``verify`` plan first; a worker process keeps the plans it made
(``_PLANS``, keyed by mission text, parameters and planner options), so a Monte Carlo
of 1000 seeds plans once per worker, not 1000 times. The plan's times in a row are
those of the solve that made it.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import sys
import time
from dataclasses import fields
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from stlplan.backends import PlanOptions
from stlplan.campaign.campaign_file import Campaign, parse_options
from stlplan.campaign.store import Store, job_key
from stlplan.errors import StlplanError

#: verdicts that count as a success in the report's success rate; for ``falsify`` the
#: success is the falsifier's, a violation found and confirmed (the falsification rate
#: of ARCH-COMP), never "not falsified" (which proves nothing)
SUCCESS = ("satisfied", "safe", "coordinated", "falsified")
_PLANS: dict[str, Any] = {}
_MISSIONS: dict[str, Any] = {}
#: the plan options a job passes on: every ``PlanOptions`` field but the run's reporting
#: and files (a plan job's campaign seed is its --solver-seed: ``parse_options``)
_PLAN_OPTIONS = ("backend", *(f.name for f in fields(PlanOptions)
                              if f.name not in ("progress", "verbose", "write_model")))


def _mission(job: Mapping[str, Any]):
    """Load the job's mission (frozen data), once per worker process and mission point.

    Once for each text, path and parameter point (0.1 s a load: 2 % of a Monte Carlo
    run's job).
    """
    from stlplan.mission.loader import _mission_name, loads_mission
    key = json.dumps([job["text"], job["mission"], job["params"]], sort_keys=True)
    if key not in _MISSIONS:
        _MISSIONS[key] = loads_mission(job["text"], job["mission"],
                                       _mission_name(Path(job["mission"]).stem),
                                       overrides=job["params"])
    return _MISSIONS[key]


def _plan(mission, job: Mapping[str, Any], kwargs: dict[str, Any]):
    """Plan ``mission`` with planner ``kwargs``, once per worker process."""
    from stlplan.backends import plan
    key = hashlib.sha256(json.dumps([job["text"], job["params"], kwargs], sort_keys=True,
                                    default=str).encode()).hexdigest()
    if key not in _PLANS:
        _PLANS[key] = plan(mission, kwargs.pop("backend", None), **kwargs)
    return _PLANS[key]


def _plan_kwargs(args, names=_PLAN_OPTIONS) -> dict[str, Any]:
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def plan_fields(p) -> dict[str, Any]:
    """Return a plan's row fields: status, monitor robustness on its samples, sizes, times.

    Parameters
    ----------
    p : Plan
        The plan a job made (its report may be None).

    Returns
    -------
    dict of str to Any
        ``status``, ``plan_robustness`` (the monitor's, on the plan's samples),
        ``milp_robustness`` and, with a solve report, ``build_seconds`` and
        ``solve_seconds`` (s), model sizes, objective and gap.
    """
    r = p.report
    out: dict[str, Any] = {"status": str(p.status), "plan_robustness": p.robustness,
                           "milp_robustness": p.milp_robustness}
    if r is not None:
        out.update(build_seconds=r.build_seconds, solve_seconds=r.solve_seconds,
                   variables=r.variables, binaries=r.binaries, constraints=r.rows,
                   objective=r.objective, gap=r.gap)
    return out


def _verdict(ok: bool | None, yes: str = "satisfied", no: str = "violated") -> str | None:
    return None if ok is None else (yes if ok else no)


def _job_plan(mission, args) -> dict[str, Any]:
    from stlplan.backends import plan
    kw = _plan_kwargs(args)
    p = plan(mission, kw.pop("backend", None), **kw)
    return {**plan_fields(p), "robustness": p.robustness,
            "verdict": _verdict(p.satisfied if p.trajectories else None)}


def _execution_fields(ex) -> dict[str, Any]:
    return {"robustness": ex.robustness, "verdict": _verdict(ex.satisfied),
            "interrupted": ex.interrupted,
            "updates": ex.n_updates, "samples": ex.samples, "max_deviation": ex.max_deviation,
            "within_tube": ex.within_tube}


def _job_run(mission, args, job) -> dict[str, Any]:
    from stlplan.control.command import _options, execute
    if mission.network is not None:
        return _job_coordinate(mission, args, job)
    tube = args.tube if args.tube is not None else args.epsilon
    p = _plan(mission, job, _plan_kwargs(args))
    row = plan_fields(p)
    if not p.trajectories:
        return {**row, "verdict": None, "robustness": None}
    return {**row, **_execution_fields(execute(mission, p, _options(args, tube)))}


def _job_track(mission, args, job) -> dict[str, Any]:
    from stlplan.control.command import _options, execute
    from stlplan.mission.fingerprint import check_plan_matches
    from stlplan.results import Plan
    p = Plan.read(args.plan)
    check_plan_matches(mission, p, args.plan, job["mission"])
    options = _options(args, args.tube)
    if args.disturbance_file:
        from stlplan.campaign.falsify import replay_options
        options = replay_options(args.disturbance_file, options, p, mission)
    return {**plan_fields(p), **_execution_fields(execute(mission, p, options))}


def _job_verify(mission, args, job) -> dict[str, Any]:
    from stlplan.verify.command import _gains, uncertainty
    from stlplan.verify.tubes import verify_plan
    p = _plan(mission, job, {})
    row = plan_fields(p)
    if not p.trajectories:
        return {**row, "verdict": None, "robustness": None}
    unc = uncertainty(args)
    v = verify_plan(mission, p, unc, _gains(args.gain), args.order, args.scheme,
                    not args.samples_only, args.substeps, args.separation,
                    ("<planned>", job["mission"]))
    r = v.report
    return {**row, "verdict": _verdict(r.safe, "safe", "unsafe"),
            "robustness": r.min_clearance, "min_clearance": r.min_clearance,
            "first_unsafe": r.first_unsafe}


def _job_coordinate(mission, args, job) -> dict[str, Any]:
    import numpy as np

    from stlplan.control.coordination import coordinate
    from stlplan.control.coordination_command import plan_with_margin
    from stlplan.results import Plan
    key = "coord:" + hashlib.sha256(json.dumps(
        [job["text"], job["params"], args.backend, args.epsilon, args.disturbance],
        sort_keys=True).encode()).hexdigest()
    if key not in _PLANS and not getattr(args, "plan", None):
        with contextlib.redirect_stdout(io.StringIO()):      # it prints the margin used
            _PLANS[key] = plan_with_margin(mission, args.backend, args.epsilon,
                                           args.disturbance)
    p = Plan.read(args.plan) if getattr(args, "plan", None) else _PLANS[key]
    row = plan_fields(p)
    if not p.trajectories:
        return {**row, "verdict": None, "robustness": None}
    if getattr(args, "delay", None):
        raise StlplanError("a campaign's coordinate jobs take no delay option (start "
                           "delays: run `stlplan coordinate --delay` itself)")
    trigger = getattr(args, "trigger", None)         # run's trigger is a tracking rule
    r = coordinate(mission, p, seed=args.seed, disturbance=args.disturbance,
                   trigger=trigger if isinstance(trigger, float) else None,
                   gamma0=np.zeros(len(mission.agents)))
    return {**row, "verdict": r.verdict, "robustness": r.robustness,
            "spread": r.arrival_spread, "messages": r.messages, "guaranteed": r.guaranteed}


def _job_falsify(mission, args, job) -> dict[str, Any]:
    """Run ``stlplan falsify`` as a job; the verdict is the falsification's.

    The plan is the one given (``plan``), else planned once per worker (a cooperative
    mission with coordinate's margin, another for ``epsilon``); the verdict is that of
    the best input executed again.
    """
    from stlplan.campaign.falsify_command import make_loop, make_plan, search
    from stlplan.results import Plan
    if getattr(args, "plan", None):
        p = Plan.read(args.plan)
    elif mission.network is not None:
        key = "falsify:" + hashlib.sha256(json.dumps(
            [job["text"], job["params"], args.backend, args.epsilon, args.disturbance],
            sort_keys=True).encode()).hexdigest()
        if key not in _PLANS:
            _PLANS[key] = make_plan(args, mission, quiet=True)
        p = _PLANS[key]
    else:
        p = _plan(mission, job, _plan_kwargs(args, ("backend", "epsilon")))
    row = plan_fields(p)
    if not p.trajectories:
        return {**row, "verdict": None, "robustness": None}
    loop, space = make_loop(args, mission, p)
    res = search(args, loop, space)
    return {**row, "verdict": "falsified" if res.falsified else "not falsified",
            "robustness": res.robustness, "simulations": res.simulations,
            "simulations_to_falsify": res.simulations_to_falsify,
            "stopped": res.trace.reason, "interrupted": res.interrupted}


_COMMANDS: dict[str, Callable] = {"plan": lambda m, a, j: _job_plan(m, a), "run": _job_run,
                                  "track": _job_track, "verify": _job_verify,
                                  "coordinate": _job_coordinate, "falsify": _job_falsify}


def run_job(job: Mapping[str, Any]) -> dict[str, Any]:
    """Run one job (a dict from ``Campaign.jobs``) in this process.

    Top level and picklable: this is what the engine ships to the workers.

    Parameters
    ----------
    job : mapping
        The job: mission text and path, command, options, parameters.

    Returns
    -------
    dict of str to Any
        Its result fields (the row without the job's own fields).
    """
    mission = _mission(job)
    args = parse_options(job["command"], job["options"], job["mission"])
    row = _COMMANDS[job["command"]](mission, args, job)
    if row.get("status") == "interrupted" or row.get("interrupted"):
        # Ctrl-C reached this process during the job: the solver or the simulation
        # kept its best so far, but the job did not finish: stop the campaign, do not
        # record it (a rerun does it again)
        raise KeyboardInterrupt
    return row


def job_row(job: Mapping[str, Any], key: str) -> dict[str, Any]:
    """Return the fields of a row that say which job it is (the mission's text is in the key).

    Parameters
    ----------
    job : mapping of str to Any
        The job, as from ``Campaign.jobs``.
    key : str
        Its key (:func:`stlplan.campaign.store.job_key`).

    Returns
    -------
    dict of str to Any
        ``key``, ``mission`` (path), ``command``, ``params``, ``options`` and ``seed``
        (None when the options have none).
    """
    return {"key": key, "mission": job["mission"], "command": job["command"],
            "params": dict(job["params"]), "options": dict(job["options"]),
            "seed": job["options"].get("seed")}


def _file_hashes(options: Mapping[str, Any]) -> dict[str, str | None]:
    """sha256 of each input file an option names (a changed plan is a new job)."""
    from stlplan.campaign.campaign_file import FILE_OPTIONS
    out: dict[str, str | None] = {}
    for name in FILE_OPTIONS:
        if isinstance(options.get(name), str):
            try:
                out[name] = hashlib.sha256(Path(options[name]).read_bytes()).hexdigest()
            except OSError:
                out[name] = None          # the job itself reports the missing file
    return out


def _job_key(job: Mapping[str, Any]) -> str:
    """Return the key of a job of ``Campaign.jobs`` (its input files' contents included)."""
    files = _file_hashes(job["options"])
    return job_key({**{k: job[k] for k in ("text", "params", "command", "options")},
                    **({"files": files} if files else {})})


def plan_jobs(camp: Campaign, store: Store) -> tuple[list[dict], list[str], int]:
    """List the campaign's distinct jobs minus those with a successful row in ``store``.

    Returns (jobs to run, their keys, the number of jobs already done).

    Parameters
    ----------
    camp : Campaign
        The campaign.
    store : Store
        The campaign folder's rows.

    Returns
    -------
    tuple
        ``(jobs, keys, skipped)``: the jobs to run (duplicates by key dropped), their
        keys, and the number with a successful row already.

    Raises
    ------
    StlplanError
        On a row of ``store`` that does not match the row schema, or a row of another
        campaign (its ``campaign`` name differs: the rows are never mixed).
    """
    latest = store.latest()
    for row in latest.values():
        other = row.get("campaign")
        if other is not None and other != camp.name:
            raise StlplanError(f"--out {store.folder}: holds the results of campaign "
                               f"{other!r} ({store.path}), not of {camp.name!r}; give "
                               f"this campaign its own --out folder")
    done = {key for key, row in latest.items() if row.get("error") is None}
    jobs, keys, seen, skipped = [], [], set(), 0
    for job in camp.jobs():
        key = _job_key(job)
        if key in seen:
            continue
        seen.add(key)
        if key in done:
            skipped += 1
            continue
        jobs.append(job)
        keys.append(key)
    return jobs, keys, skipped


class _Progress:
    """done / running / failed and an ETA on stderr (tqdm), or nothing (quiet)."""

    def __init__(self, total: int, workers: int, quiet: bool) -> None:
        self.total, self.workers, self.done, self.failed = total, workers, 0, 0
        self.bar: Any = None
        if not quiet and total:
            from tqdm import tqdm
            self.bar = tqdm(total=total, file=sys.stderr, unit="job", dynamic_ncols=True,
                            smoothing=0.1)
            self._postfix()

    def _postfix(self) -> None:
        running = min(self.workers, self.total - self.done - self.failed)
        self.bar.set_postfix_str(f"done {self.done}, running {running}, failed {self.failed}")

    def update(self, ok: bool) -> None:
        self.done += ok
        self.failed += not ok
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_campaign(camp: Campaign, out: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None, cluster: str | None = None,
                 quiet: bool = True) -> dict[str, float]:
    """Run every job of ``camp`` not yet done in folder ``out``, appending each row as it arrives.

    A job with a successful row in ``out`` (same key: mission, options, parameters,
    seed, input files' contents) is skipped, so a stopped campaign resumes. A
    KeyboardInterrupt propagates after the finished rows are written (the caller exits
    130).

    Parameters
    ----------
    camp : Campaign
        The campaign (``load_campaign``).
    out : str or Path
        The results folder (created if missing).
    scheduler : str, optional
        A Dask scheduler address, or ``"serial"`` (``Engine``).
    workers : int, optional
        Worker processes; default the campaign's ``workers``, else one per core.
    cluster : str, optional
        A batch-system cluster kind (``Engine``).
    quiet : bool, default True
        No progress bar.

    Returns
    -------
    dict of str to float
        Counts ``"jobs"``, ``"skipped"``, ``"ran"``, ``"failed"`` and the engine's
        ``"startup_seconds"`` (cluster and workers up, stlplan.campaign.preload imported
        on them).

    Raises
    ------
    StlplanError
        If the engine cannot start (``Engine``), ``out`` holds rows of another campaign
        (by name), or another sweep is writing to ``out`` (``Store.lock``).
    """
    store = Store(out)
    store.create()
    with store.lock():                  # one sweep at a time per folder
        return _run_locked(camp, store, scheduler, workers, cluster, quiet)


def _run_locked(camp: Campaign, store: Store, scheduler: str | None, workers: int | None,
                cluster: str | None, quiet: bool) -> dict[str, float]:
    """``run_campaign`` once the folder's lock is held."""
    from stlplan.campaign.engine import Engine
    jobs, keys, skipped = plan_jobs(camp, store)
    counts = {"jobs": len(jobs) + skipped, "skipped": skipped, "ran": 0, "failed": 0,
              "startup_seconds": 0.0}
    if not jobs:
        return counts
    engine = Engine(scheduler=scheduler, workers=workers or camp.workers, cluster=cluster,
                    preload=("stlplan.campaign.preload",))
    with engine:
        counts["startup_seconds"] = engine.startup_seconds
        progress = _Progress(len(jobs), engine.workers, quiet)     # once the workers are up
        try:
            for res in engine.map(run_job, jobs, timeout=camp.timeout, retries=camp.retries):
                row = {**job_row(jobs[res.index], keys[res.index]), "campaign": camp.name,
                       **(res.value or {}),
                       "error": res.error, "attempts": res.attempts, "seconds": res.seconds}
                store.append(row)
                counts["ran"] += 1
                counts["failed"] += res.error is not None
                progress.update(res.error is None)
        finally:
            progress.close()
    return counts


def run_command(args, command: str | None = None) -> int:
    """Run ``stlplan sweep`` (see stlplan.campaign.command); return the exit code.

    Also ``stlplan falsify --campaign``, with ``command`` "falsify" (the campaign's
    command must be that one).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``sweep`` (or ``falsify --campaign``) options: campaign, out,
        report, scheduler, workers, cluster, quiet.
    command : str or None
        The command the campaign must have (``"falsify"``); None: any.

    Returns
    -------
    int
        0 every job ran (or the report was re-rendered), 1 some job failed, 130
        interrupted by Ctrl-C (finished rows kept).

    Raises
    ------
    StlplanError
        On a missing campaign without ``--report`` and ``--out``, a campaign of another
        command, a bad campaign file, or an engine that cannot start.
    """
    from stlplan.campaign.campaign_file import load_campaign
    from stlplan.campaign.report import render
    from stlplan.status import EXIT_INTERRUPTED, EXIT_NO, EXIT_OK
    if args.campaign is None:
        if not (args.report and args.out):
            raise StlplanError("sweep needs CAMPAIGN.toml, or --report DIR with --out "
                               "CAMPAIGN_FOLDER to re-render a campaign's summary")
        print(render(Store(args.out), args.report))
        return EXIT_OK
    camp = load_campaign(args.campaign)
    if command is not None and camp.command != command:
        raise StlplanError(f"{args.campaign}: its command is {camp.command!r}; `stlplan "
                           f"{command} --campaign` runs campaigns with command = "
                           f"\"{command}\" (run this one with `stlplan sweep`)")
    out = Path(args.out) if args.out else camp.out
    t0 = time.perf_counter()
    try:
        counts = run_campaign(camp, out, scheduler=args.scheduler, workers=args.workers,
                              cluster=args.cluster, quiet=args.quiet)
    except KeyboardInterrupt:
        rows = len(Store(out).done())
        print(f"stlplan sweep: interrupted (Ctrl-C); {rows} finished job(s) kept in "
              f"{out / 'results.jsonl'}; run the same command again to finish the rest",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"campaign   {camp.name}  ({args.campaign}): {counts['jobs']} job(s), "
          f"{counts['skipped']} already done, {counts['ran']} run, {counts['failed']} "
          f"failed, in {time.perf_counter() - t0:.1f} s (of which start-up of the "
          f"workers {counts['startup_seconds']:.1f} s)")
    print(f"results    {out / 'results.jsonl'}")
    # the report is this campaign's: rows of jobs it no longer has (an edited grid) are
    # kept in the file but left out
    keys = {_job_key(job) for job in camp.jobs()}
    print(render(Store(out), args.report, camp.swept, keys=keys))
    return EXIT_NO if counts["failed"] else EXIT_OK
