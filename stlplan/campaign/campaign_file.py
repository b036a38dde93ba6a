"""Campaign files (``*.toml``, issue 19): what ``stlplan sweep`` runs, validated first.

Validated before anything runs, every error at ``file:line:col`` with the offending
line quoted.

    [campaign]
    name = "unicycle_sweep"            # default: the file's stem
    missions = ["../unicycle_seed.stl"] # paths or globs, relative to this file
    command = "run"                     # plan | run | track | verify | coordinate | falsify
    out = "unicycle_sweep.results"      # campaign folder (default: <stem>.results/)
    workers = 2                         # default: one per core
    timeout = 300                       # seconds per job (default: none)
    retries = 1                         # further attempts after a failure
    seeds = [0, 1, 2]                   # or: seed = 0 and repetitions = 3

    [options]        # fixed options of the command, as on its command line, no "--"
    plant = "unicycle"                  # flags: true / false; lists: repeated options
    [params]         # fixed values of the missions' `param` declarations
    [grid.options]   # lists: every combination (with [grid.params])
    epsilon = [0.0, 0.1, 0.25]
    [grid.params]
    [random]         # a random sample, crossed with the grid
    samples = 50
    seed = 1
    [random.options] # {low = A, high = B} uniform; add integer = true or log = true;
    [random.params]  # or {choices = [...]}

Each job is one mission x one grid point x one random point x one seed; the seed is
the command's ``--seed`` (tracking disturbances, coordination's network draws; for
``plan``, which has none, the MILP solver's ``--solver-seed``). Options are checked by
the command's own argument parser, parameters by loading each mission with them.

tomllib reports no positions, so a key's position is found in the text
(``locate``): the line of ``key =`` inside its table's ``[header]``.
"""

from __future__ import annotations

import argparse
import functools
import glob
import itertools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stlplan.errors import StlplanError
from stlplan.source import Loc

COMMANDS = ("plan", "run", "track", "verify", "coordinate", "falsify")
#: options a campaign may not give: outputs (one folder holds every result), the
#: mission (``missions``), its parameters (``params``), and console switches
FORBIDDEN = frozenset({"output", "o", "plot", "csv", "plot_time", "write_model", "plan_output",
                       "spec", "set", "verbose", "stats", "quiet", "steps", "samples",
                       # falsify: the campaign runs the jobs (no nested campaign or engine)
                       "campaign", "replay", "workers", "scheduler", "cluster", "out",
                       "report"})
#: options naming input files (relative to the campaign file; their contents are part
#: of a job's key)
FILE_OPTIONS = ("plan", "disturbance_file", "gain")
_TOP = {"campaign", "options", "params", "grid", "random"}
_CAMPAIGN_KEYS = {"name", "missions", "command", "out", "workers", "timeout", "retries",
                  "seeds", "seed", "repetitions"}
_DIST_KEYS = {"low", "high", "integer", "log", "choices"}
#: the most jobs a campaign may list (each is a row of results.jsonl and a dict in memory)
MAX_JOBS = 1_000_000
#: the largest seed (``cli_types``' seeds are in 0..2^31-1)
_MAX_SEED = 2**31 - 1


def locate(text: str, file: str, table: str, key: str | None = None) -> Loc | None:
    r"""Find where ``key`` (None: the table's header) stands in table ``table`` of a TOML text.

    ``table`` is "" for the top level, "grid.options" for ``[grid.options]``.

    >>> locate("[a]\nx = 1\n[b]\nx = 2\n", "f.toml", "b", "x").line
    4

    Parameters
    ----------
    text : str
        The TOML text.
    file : str
        The file's name, for the location.
    table : str
        The dotted table name, "" for the top level.
    key : str or None
        The key looked for; None: the table's header. A key not found as ``key =`` is
        looked for as a sub-table ``[table.key]``.

    Returns
    -------
    Loc or None
        The key's (1-based) line and columns; else the table's header; None when
        neither is in the text.
    """
    current, header = "", None
    for n, line in enumerate(text.split("\n"), 1):
        stripped = line.strip()
        m = re.match(r"\[\s*([^\]]+?)\s*\]", stripped)
        if m and not stripped.startswith("[["):
            current = re.sub(r"\s*\.\s*", ".", m.group(1)).replace('"', "")
            if current == table:
                header = Loc(n, line.index("[") + 1, n, len(line.rstrip()), file, text)
            continue
        if key is not None and current == table:
            k = re.match(r"\s*(\"?)(" + re.escape(key) + r")\1\s*=", line)
            if k:
                col = k.start(2) + 1
                return Loc(n, col, n, col + len(key) - 1, file, text)
    if key is not None:             # a sub-table: [table.key]
        sub = locate(text, file, f"{table}.{key}" if table else key)
        if sub is not None:
            return sub
    return header


@dataclass(frozen=True)
class Dist:
    """A random parameter: uniform on [low, high], log-uniform, whole numbers, or a choice.

    Parameters
    ----------
    low, high : float, default 0.0
        The range.
    integer : bool, default False
        Round to whole numbers.
    log : bool, default False
        Log-uniform instead of uniform (``low`` > 0).
    choices : tuple, default ()
        Draw one of these instead.
    """

    low: float = 0.0
    high: float = 0.0
    integer: bool = False
    log: bool = False
    choices: tuple = ()

    def draw(self, rng) -> Any:
        """Draw a value with the numpy Generator ``rng``: a choice, or (log-)uniform.

        Parameters
        ----------
        rng : numpy.random.Generator
            The random source.

        Returns
        -------
        Any
            One of ``choices``; else a float in [low, high] (rounded to an int when
            ``integer``).
        """
        if self.choices:
            return self.choices[int(rng.integers(len(self.choices)))]
        if self.log:
            value = math.exp(rng.uniform(math.log(self.low), math.log(self.high)))
        else:
            value = float(rng.uniform(self.low, self.high))
        return int(round(value)) if self.integer else value


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file; ``jobs`` lists what it runs."""

    path: Path
    name: str
    missions: tuple[Path, ...]
    command: str
    out: Path
    options: Mapping[str, Any] = field(default_factory=dict)
    params: Mapping[str, float] = field(default_factory=dict)
    grid_options: Mapping[str, tuple] = field(default_factory=dict)
    grid_params: Mapping[str, tuple] = field(default_factory=dict)
    random_samples: int = 0
    random_seed: int = 0
    random_options: Mapping[str, Dist] = field(default_factory=dict)
    random_params: Mapping[str, Dist] = field(default_factory=dict)
    seeds: tuple[int | None, ...] = (None,)
    workers: int | None = None
    timeout: float | None = None
    retries: int = 1

    @property
    def swept(self) -> tuple[str, ...]:
        """The names that vary between jobs ("params.X", "options.Y", "seed").

        Returns
        -------
        tuple of str
            The grid's and the random sample's parameters and options, then ``"seed"`` when
            there are several seeds.
        """
        names = [f"params.{k}" for k in (*self.grid_params, *self.random_params)]
        names += [f"options.{k}" for k in (*self.grid_options, *self.random_options)]
        return tuple(names) + (("seed",) if len(self.seeds) > 1 else ())

    def points(self) -> list[tuple[dict, dict]]:
        """Every (params, options) point of the grid crossed with the random sample.

        Returns
        -------
        list of (dict, dict)
            ``(params, options)`` per point: the fixed values, overridden by the grid
            point, then by the random draw (drawn with ``random_seed``, the same draws for
            every grid point).
        """
        import numpy as np
        grid = [*(("params", k, v) for k, v in self.grid_params.items()),
                *(("options", k, v) for k, v in self.grid_options.items())]
        rng = np.random.default_rng(self.random_seed)
        draws = [({k: d.draw(rng) for k, d in self.random_params.items()},
                  {k: d.draw(rng) for k, d in self.random_options.items()})
                 for _ in range(self.random_samples)] or [({}, {})]
        out = []
        for combo in itertools.product(*(v for _, _, v in grid)):
            p, o = dict(self.params), dict(self.options)
            for (kind, k, _), value in zip(grid, combo, strict=True):
                (p if kind == "params" else o)[k] = value
            out += [({**p, **dp}, {**o, **do}) for dp, do in draws]
        return out

    def jobs(self) -> list[dict[str, Any]]:
        """List every job, in a fixed order: missions, then grid/random points, then seeds.

        Each job is a plain dict (mission path and text, params, command, options with the
        seed).

        Returns
        -------
        list of dict
            Keys ``mission`` (path as str), ``text``, ``params``, ``command`` and
            ``options`` (with ``seed`` unless the seed is None).
        """
        out = []
        for mission in self.missions:
            text = mission.read_text(encoding="utf-8-sig")
            for params, options in self.points():
                for seed in self.seeds:
                    opts = dict(options) if seed is None else {**options, "seed": seed}
                    out.append({"mission": str(mission), "text": text, "params": params,
                                "command": self.command, "options": opts})
        return out


class _Reader:
    """Validation of one parsed campaign file, errors located in its text."""

    def __init__(self, path: Path, text: str, data: dict) -> None:
        self.path, self.text, self.data, self.file = path, text, data, str(path)

    def fail(self, message: str, table: str, key: str | None = None,
             hint: str | None = None) -> StlplanError:
        return StlplanError(message, locate(self.text, self.file, table, key), hint=hint)

    def table(self, name: str, parent: dict | None = None) -> dict:
        """Sub-table ``name`` (dotted) of the file, {} when absent."""
        value: Any = self.data if parent is None else parent
        for part in name.split("."):
            value = value.get(part, {}) if isinstance(value, dict) else None
            if not isinstance(value, dict):
                raise self.fail(f"[{name}] must be a table", name.rsplit(".", 1)[0],
                                part)
        return value

    def keys(self, table: str, allowed: set[str]) -> None:
        for key in self.table(table):
            if key not in allowed:
                raise self.fail(f"unknown key {key!r} in [{table}]; expected one of: "
                                + ", ".join(sorted(allowed)), table, key)

    def number(self, table: str, key: str, value: Any, lo: float | None = None,
               integer: bool = False, strict: bool = False) -> Any:
        kind = int if integer else (int, float)
        if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value):
            raise self.fail(f"{key} must be a {'whole' if integer else 'finite'} number, "
                            f"got {value!r}", table, key)
        if lo is not None and (value <= lo if strict else value < lo):
            raise self.fail(f"{key} must be {'>' if strict else '>='} {lo:g}, got {value!r}",
                            table, key)
        return value

    def campaign(self) -> Campaign:
        for key in self.data:
            if key not in _TOP:
                raise self.fail(f"unknown table or key {key!r}; expected: "
                                + ", ".join(sorted(_TOP)), "", key)
        self.keys("campaign", _CAMPAIGN_KEYS)
        self.keys("grid", {"options", "params"})
        c = self.table("campaign")
        command = c.get("command")
        if command not in COMMANDS:
            raise self.fail(f"command must be one of {', '.join(COMMANDS)}, got {command!r}",
                            "campaign", "command" if "command" in c else None)
        missions = self.missions(c)
        out = c.get("out", f"{self.path.stem}.results")
        if not isinstance(out, str) or not out:
            raise self.fail("out must be a folder name", "campaign", "out")
        workers = c.get("workers")
        timeout = c.get("timeout")
        retries = c.get("retries", 1)
        if workers is not None:
            self.number("campaign", "workers", workers, 1, integer=True)
        if timeout is not None:
            self.number("campaign", "timeout", timeout, 0, strict=True)
        self.number("campaign", "retries", retries, 0, integer=True)
        name = c.get("name", self.path.stem)
        if not isinstance(name, str):
            raise self.fail("name must be a string", "campaign", "name")
        options = self.options("options")
        for key in FILE_OPTIONS:          # input files, like missions: beside this file
            if isinstance(options.get(key), str):
                options[key] = str(self.path.parent / options[key])
        camp = Campaign(path=self.path, name=name, missions=missions, command=command,
                        out=self.path.parent / out, options=options,
                        params=self.params("params"),
                        grid_options=self.grid("grid.options", self.options),
                        grid_params=self.grid("grid.params", self.params),
                        **self.random(), seeds=self.seeds(c), workers=workers,
                        timeout=None if timeout is None else float(timeout), retries=retries)
        self.check_size(camp)
        self.check_seed_option(camp)
        self.check_options(camp)
        self.check_params(camp)
        if command == "falsify":
            self.check_falsify(camp)
        return camp

    def check_falsify(self, camp: Campaign) -> None:
        """Check that a falsification campaign can run.

        A falsification of a mission without a network searches a disturbance bound
        (``disturbance``, an option the campaign must set); a cooperative one is planned in
        the job when no ``plan`` is given.
        """
        from stlplan.mission.loader import load_mission
        given = {**camp.options, **camp.grid_options, **camp.random_options}
        for mission in camp.missions:
            if load_mission(mission).network is None and "disturbance" not in given:
                raise self.fail(f"falsify: mission {mission} has no network, so the search "
                                "needs a disturbance bound: set disturbance = D (m/s) in "
                                "[options] or sweep it", "options")

    def missions(self, c: dict) -> tuple[Path, ...]:
        raw = c.get("missions")
        if isinstance(raw, str):
            raw = [raw]
        if not raw or not isinstance(raw, list) or not all(isinstance(m, str) for m in raw):
            raise self.fail("missions must be a list of mission files or globs "
                            '(e.g. missions = ["specs/*.stl"])', "campaign",
                            "missions" if "missions" in c else None)
        found: list[Path] = []
        for pattern in raw:
            full = str(self.path.parent / pattern)
            hits = sorted(glob.glob(full)) if glob.has_magic(pattern) else (
                [full] if Path(full).is_file() else [])
            if not hits:
                raise self.fail(f"no mission file matches {pattern!r} (relative to "
                                f"{self.path.parent})", "campaign", "missions")
            found += [Path(h) for h in hits if Path(h) not in found]
        return tuple(found)

    def options(self, table: str, data: dict | None = None) -> dict[str, Any]:
        data = self.table(table) if data is None else data
        for key, value in data.items():
            if key.replace("-", "_") in FORBIDDEN:
                raise self.fail(f"option {key!r} cannot be set by a campaign (outputs go to "
                                "the campaign folder; missions and their parameters have "
                                "their own keys)", table, key)
            if not isinstance(value, (bool, int, float, str, list)):
                raise self.fail(f"option {key} must be a number, string, true/false or a "
                                "list", table, key)
        return dict(data)

    def params(self, table: str, data: dict | None = None) -> dict[str, float]:
        data = self.table(table) if data is None else data
        for key, value in data.items():
            self.number(table, key, value)
        return dict(data)

    def grid(self, table: str, check) -> dict[str, tuple]:
        data = self.table(table)
        for key, values in data.items():
            if not isinstance(values, list) or not values:
                raise self.fail(f"{key} must be a non-empty list of values to sweep, e.g. "
                                f"{key} = [1, 2, 3]", table, key)
            if table == "grid.params":
                for v in values:
                    self.number(table, key, v)
            else:
                for v in values:
                    check(table, {key: v})
        return {k: tuple(v) for k, v in data.items()}

    def random(self) -> dict[str, Any]:
        r = self.table("random")
        self.keys("random", {"samples", "seed", "options", "params"})
        samples = r.get("samples", 0)
        self.number("random", "samples", samples, 0, integer=True)
        seed = r.get("seed", 0)
        self.number("random", "seed", seed, 0, integer=True)
        dists = {kind: {k: self.dist(f"random.{kind}", k, v)
                        for k, v in self.table(f"random.{kind}").items()}
                 for kind in ("options", "params")}
        if (dists["options"] or dists["params"]) and not samples:
            raise self.fail("[random] needs samples = N (how many random points to draw)",
                            "random", "samples" if "samples" in r else None)
        return {"random_samples": samples, "random_seed": seed,
                "random_options": dists["options"], "random_params": dists["params"]}

    def dist(self, table: str, key: str, value: Any) -> Dist:
        if table == "random.options":
            self.options(table, {key: 0})
        if not isinstance(value, dict) or set(value) - _DIST_KEYS:
            raise self.fail(f"{key} must be {{low = A, high = B}} (optionally integer = true "
                            "or log = true) or {choices = [...]}", table, key)
        if "choices" in value:
            if not isinstance(value["choices"], list) or not value["choices"]:
                raise self.fail(f"{key}: choices must be a non-empty list", table, key)
            return Dist(choices=tuple(value["choices"]))
        if "low" not in value or "high" not in value:
            raise self.fail(f"{key} needs both low and high", table, key)
        lo, hi = (self.number(table, key, value[b]) for b in ("low", "high"))
        if not lo <= hi:
            raise self.fail(f"{key}: expected low <= high, got {lo!r} > {hi!r}", table, key)
        log, integer = bool(value.get("log", False)), bool(value.get("integer", False))
        if log and lo <= 0:
            raise self.fail(f"{key}: log = true needs low > 0", table, key)
        return Dist(float(lo), float(hi), integer, log)

    def seeds(self, c: dict) -> tuple[int | None, ...]:
        if "seeds" in c and ("seed" in c or "repetitions" in c):
            raise self.fail("give seeds = [...] or seed = S with repetitions = N, not both",
                            "campaign", "seeds")
        if "seeds" in c:
            seeds = c["seeds"]
            if not isinstance(seeds, list) or not seeds:
                raise self.fail("seeds must be a non-empty list of whole numbers",
                                "campaign", "seeds")
            for s in seeds:
                self.number("campaign", "seeds", s, 0, integer=True)
                if s > _MAX_SEED:
                    raise self.fail(f"seeds must be at most {_MAX_SEED}, got {s}",
                                    "campaign", "seeds")
            if len(set(seeds)) != len(seeds):
                raise self.fail("seeds repeat a value (the jobs would be the same)",
                                "campaign", "seeds")
            return tuple(seeds)
        if "seed" not in c and "repetitions" not in c:
            return (None,)
        first = self.number("campaign", "seed", c.get("seed", 0), 0, integer=True)
        reps = self.number("campaign", "repetitions", c.get("repetitions", 1), 1, integer=True)
        if reps > MAX_JOBS:              # before the seeds are listed
            raise self.fail(f"repetitions must be at most {MAX_JOBS:.0e}, got {reps}",
                            "campaign", "repetitions")
        if first + reps - 1 > _MAX_SEED:
            raise self.fail(f"the seeds {first}..{first + reps - 1} go past the largest seed "
                            f"{_MAX_SEED}", "campaign", "seed" if "seed" in c else
                            "repetitions")
        return tuple(range(first, first + reps))

    def check_size(self, camp: Campaign) -> None:
        grids = [*camp.grid_params.values(), *camp.grid_options.values()]
        n = len(camp.missions) * math.prod(len(v) for v in grids) \
            * max(1, camp.random_samples) * len(camp.seeds)
        if n > MAX_JOBS:
            table = ("grid.options" if camp.grid_options else "grid.params") if grids else (
                "random" if camp.random_samples else "campaign")
            raise self.fail(f"the campaign lists {n:.3g} jobs ({len(camp.missions)} "
                            f"mission(s) x {math.prod(len(v) for v in grids)} grid point(s) "
                            f"x {max(1, camp.random_samples)} random point(s) x "
                            f"{len(camp.seeds)} seed(s)); at most {MAX_JOBS:.0e} are run",
                            table, hint="sweep fewer values, or split the campaign")

    def check_seed_option(self, camp: Campaign) -> None:
        varied = {**camp.grid_options, **camp.random_options, **camp.options}
        if camp.seeds != (None,) and "seed" in varied:
            table = "options" if "seed" in camp.options else (
                "grid.options" if "seed" in camp.grid_options else "random.options")
            raise self.fail("the seed comes from [campaign] seeds / seed + repetitions; "
                            "do not also give it as an option", table, "seed")

    def check_options(self, camp: Campaign) -> None:
        """Every option value, alone with the fixed ones, through the command's parser."""
        base = dict(camp.options)
        plan = {"plan": base["plan"]} if "plan" in base else {}
        for key, value in base.items():
            parse_options(camp.command, {**plan, key: value}, camp.missions[0],
                          lambda msg, k=key: self.fail(msg, "options", k))
        parse_options(camp.command, base, camp.missions[0],
                      lambda msg: self.fail(msg, "options"))
        for key, vs in camp.grid_options.items():
            for v in vs:
                parse_options(camp.command, {**base, key: v}, camp.missions[0],
                              lambda msg, k=key: self.fail(msg, "grid.options", k))
        for key, d in camp.random_options.items():
            for v in (d.choices or (d.low, d.high)):
                v = int(round(v)) if d.integer else v
                parse_options(camp.command, {**base, key: v}, camp.missions[0],
                              lambda msg, k=key: self.fail(msg, "random.options", k))

    def check_params(self, camp: Campaign) -> None:
        """Check every parameter name and every parameter point against every mission.

        Every parameter name must be declared by every mission, and every mission must load
        with every distinct parameter point (a bad value fails here, not in each job).
        """
        from stlplan.errors import SpecError
        from stlplan.mission.loader import load_mission
        names = {("params", k) for k in camp.params} | {
            ("grid.params", k) for k in camp.grid_params} | {
            ("random.params", k) for k in camp.random_params}
        points = {tuple(sorted(p.items())) for p, _ in camp.points()}
        for mission in camp.missions:
            declared = dict(load_mission(mission).params)
            for table, key in sorted(names):
                if key not in declared:
                    raise self.fail(f"parameter {key!r} is not declared by mission {mission} "
                                    f"(it declares: {', '.join(sorted(declared)) or 'none'})",
                                    table, key, hint=f"add `param {key} = VALUE` to it")
            for point in sorted(points):
                try:
                    load_mission(mission, dict(point))
                except SpecError as exc:
                    values = ", ".join(f"{k}={v:g}" for k, v in point)
                    raise SpecError(f"{exc.message} (with {values} from {self.file})",
                                    exc.loc, exc.hint) from None


def option_argv(options: Mapping[str, Any]) -> list[str]:
    """Spell options as command-line words: ``time_limit = 5`` -> ``--time-limit 5``.

    True gives the bare flag, false nothing, a list the option repeated.

    >>> option_argv({"time_limit": 5, "quiet": True, "stats": False, "delay": ["a=1", "b=2"]})
    ['--time-limit', '5', '--quiet', '--delay', 'a=1', '--delay', 'b=2']

    Parameters
    ----------
    options : mapping of str to Any
        Option names (underscores or dashes, no ``--``) and values.

    Returns
    -------
    list of str
        The command-line words, in the options' order.
    """
    argv: list[str] = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is True:
            argv.append(flag)
        elif value is False:
            continue
        else:
            for v in (value if isinstance(value, list) else [value]):
                argv += [flag, str(v)]
    return argv


@functools.cache
def command_parser(command: str) -> argparse.ArgumentParser:
    """Return the ``stlplan COMMAND`` argument parser itself, built once per process.

    So that a campaign's options mean exactly what they mean on the command line
    (0.15 s to build, 3 % of a Monte Carlo run's job; ``parse_options`` sets its
    ``error`` on each use).

    Parameters
    ----------
    command : str
        One of ``COMMANDS``.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser of ``stlplan.cli.build_parser`` (shared: cached).
    """
    from stlplan.cli import build_parser
    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


def _positionals(command: str, mission: str | Path, options: Mapping[str, Any]) -> list[str]:
    """Return the words ``command`` needs before the options.

    The mission, and for ``track`` ``--plan`` the plan (``plan = "PLAN.json"``).
    ``verify`` plans the mission first, so its PLAN word is a placeholder.
    """
    if command == "track":
        return [str(mission), "--plan", str(options.get("plan", ""))]
    if command == "verify":
        return [str(mission), "--plan", "<planned>"]
    return [str(mission)]


def parse_options(command: str, options: Mapping[str, Any], mission: str | Path,
                  fail=None) -> argparse.Namespace:
    """Parse ``options`` with ``stlplan COMMAND``'s own parser.

    An error becomes ``fail(message)`` (a located StlplanError) or a plain StlplanError.

    Parameters
    ----------
    command : str
        One of ``COMMANDS``.
    options : mapping of str to Any
        The job's options (see :func:`option_argv`); for ``track``, ``plan`` names the
        plan file; for ``plan``, ``seed`` becomes ``--solver-seed``.
    mission : str or Path
        The mission file, the command's positional word.
    fail : callable or None
        Maps an error message to the exception to raise (a StlplanError located in the
        campaign file); None: a plain StlplanError.

    Returns
    -------
    argparse.Namespace
        The parsed options, as the command would see them.

    Raises
    ------
    StlplanError
        When the command's parser rejects the options, or ``track`` has no ``plan``.
    """
    p = command_parser(command)

    def error(message: str):
        text = f"stlplan {command}: {message}"
        raise fail(text) if fail else StlplanError(text)
    p.error = error                       # type: ignore[method-assign]
    opts = {k: v for k, v in options.items() if not (command == "track" and k == "plan")}
    if command == "plan" and "seed" in opts:      # plan's only seed is the solver's
        opts["solver_seed"] = opts.pop("seed")
    if command == "track" and not options.get("plan"):
        error("track needs plan = \"PLAN.json\" among the options (the plan to track)")
    return p.parse_args(_positionals(command, mission, options) + option_argv(opts))


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file (TOML; docs/design.md "Campaigns").

    Parameters
    ----------
    path : str or Path
        The campaign file; mission and input paths in it are relative to its folder.

    Returns
    -------
    Campaign
        The validated campaign; ``Campaign.jobs`` lists what it runs.

    Raises
    ------
    StlplanError
        If the file cannot be read, or (at file:line:col) on invalid TOML, unknown keys,
        values of the wrong type, or mission files that do not exist.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise StlplanError(f"no such campaign file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StlplanError(f"cannot read campaign file {path}: {exc}") from None
    return loads_campaign(text, path)


def loads_campaign(text: str, path: str | Path) -> Campaign:
    r"""Validate a campaign given as TOML text (the rules of ``load_campaign``).

    Parameters
    ----------
    text : str
        The campaign's TOML text.
    path : str or Path
        The name errors give for it; its folder anchors relative paths.

    Returns
    -------
    Campaign
        The validated campaign.

    Raises
    ------
    StlplanError
        At file:line:col on invalid TOML or an invalid campaign.

    Examples
    --------
    >>> loads_campaign("[campaign]\nname = 1 2\n", "c.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    stlplan.errors.StlplanError: c.toml:2:10: error: not valid TOML: Expected newline...
    """
    path = Path(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        loc = Loc(int(m.group(1)), int(m.group(2)), file=str(path), text=text) if m else None
        message = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(exc))
        raise StlplanError(f"not valid TOML: {message}", loc) from None
    return _Reader(path, text, data).campaign()
