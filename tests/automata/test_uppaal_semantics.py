"""The UPPAAL export, run by an interpreter written here from UPPAAL's semantics and
independent of the exporter: its reachability answer must be the monitor's.

The interpreter reads the XML with ``xml.etree``: global and template declarations
(``const int``, bounded ``int[lo,hi]``, ``bool``), templates, locations, the initial
location, transitions with guards and assignments (a small recursive-descent parser
of UPPAAL's C-like expressions, no ``eval``), the system line and the ``E<>`` query.
It explores the interleaving semantics exhaustively: a state is every process's
location and every variable's value; a transition is one enabled edge of one process,
its assignments run left to right, and an assignment outside its variable's range is
an error (UPPAAL aborts on it). The model must not declare clocks, invariants,
committed/urgent locations, channels or selects: the interpreter refuses them rather
than misread them (with no clocks, UPPAAL's delays change nothing). Locations may
carry comments; an invariant a comment states is checked on every reachable state.

The oracle is brute force with the project's monitor: a formula is satisfiable on
H + 1 samples iff some trace over its propositions (0/1 signals) has robustness > 0.
Runs on one given trace observe Env's choices when ``turn`` becomes 1 (the documented
moment the propositions of step ``t``, named ``p_<name>``, are set) and must reach the
query exactly when the monitor says the trace satisfies the formula.
"""

from __future__ import annotations

import functools
import itertools
import random
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pytest

from stlplan.automata.mitl import translate
from stlplan.automata.uppaal import to_uppaal
from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.parser import parse_formula
from stlplan.logic.printer import to_text
from stlplan.logic.robustness import robustness, robustness_signal
from stlplan.logic.trace import Trace

# --------------------------------------------------------------------------- expressions
_TOKEN = re.compile(r"\s*(?:(\d+)|([A-Za-z_]\w*)|(==|!=|<=|>=|&&|\|\||[-+<>!?:().=]))")

Tree = tuple                         # ("num", v) | ("name", n) | ("loc", P, L) | (op, *args)
State = tuple[tuple[str, ...], tuple[int, ...]]   # location ids, variable values
Expr = Callable[[State], int]

_BINARY = [("||",), ("&&",), ("==", "!="), ("<", "<=", ">=", ">"), ("+", "-")]
_APPLY = {"||": lambda a, b: int(bool(a()) or bool(b())),
          "&&": lambda a, b: int(bool(a()) and bool(b())),
          "==": lambda a, b: int(a() == b()), "!=": lambda a, b: int(a() != b()),
          "<": lambda a, b: int(a() < b()), "<=": lambda a, b: int(a() <= b()),
          ">=": lambda a, b: int(a() >= b()), ">": lambda a, b: int(a() > b()),
          "+": lambda a, b: a() + b(), "-": lambda a, b: a() - b()}


class _Parser:
    """UPPAAL's (C's) precedence: ``?:`` < ``||`` < ``&&`` < ``== !=`` < ``< <= >= >``
    < ``+ -`` < unary ``! -`` < primary; binary operators associate to the left."""

    def __init__(self, text: str):
        self.toks, pos = [], 0
        while pos < len(text.rstrip()):
            m = _TOKEN.match(text, pos)
            assert m, f"cannot tokenize {text[pos:]!r}"
            self.toks.append(m.group(m.lastindex))
            pos = m.end()
        self.i = 0

    def peek(self) -> str | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, want: str | None = None) -> str:
        tok = self.peek()
        assert tok is not None and want in (None, tok), (want, tok, self.toks)
        self.i += 1
        return tok

    def expr(self) -> Tree:
        c = self.binary(0)
        if self.peek() != "?":
            return c
        self.take()
        a = self.expr()
        self.take(":")
        return ("?:", c, a, self.expr())

    def binary(self, level: int) -> Tree:
        if level == len(_BINARY):
            return self.unary()
        left = self.binary(level + 1)
        while self.peek() in _BINARY[level]:
            left = (self.take(), left, self.binary(level + 1))
        return left

    def unary(self) -> Tree:
        if self.peek() in ("!", "-"):
            return ("neg" if self.take() == "-" else "!", self.unary())
        tok = self.take()
        if tok == "(":
            e = self.expr()
            self.take(")")
            return e
        if tok.isdigit():
            return ("num", int(tok))
        if tok in ("true", "false"):
            return ("num", int(tok == "true"))
        assert re.fullmatch(r"[A-Za-z_]\w*", tok), tok
        if self.peek() == ".":                       # P.loc, in queries
            self.take()
            return ("loc", tok, self.take())
        return ("name", tok)


@functools.cache
def parse_expr(text: str) -> Tree:
    p = _Parser(text)
    tree = p.expr()
    assert p.i == len(p.toks), f"trailing tokens in {text!r}"
    return tree


def compile_expr(tree: Tree, resolve: Callable[[Tree], Expr]) -> Expr:
    """A function of the state; ``resolve`` turns a name or ``P.loc`` into one."""
    op = tree[0]
    if op == "num":
        return lambda s, v=tree[1]: v
    if op in ("name", "loc"):
        return resolve(tree)
    args = [compile_expr(t, resolve) for t in tree[1:]]
    if op == "!":
        return lambda s, a=args[0]: int(not a(s))
    if op == "neg":
        return lambda s, a=args[0]: -a(s)
    if op == "?:":
        return lambda s, c=args[0], a=args[1], b=args[2]: a(s) if c(s) else b(s)
    f, (a, b) = _APPLY[op], args
    return lambda s: f(lambda: a(s), lambda: b(s))


def parse_assignments(text: str) -> list[tuple[str, Tree]]:
    """``x = e, y = e``: commas inside parentheses do not occur in this grammar."""
    out = []
    for part in (text or "").split(","):
        if not part.strip():
            continue
        m = re.fullmatch(r"\s*([A-Za-z_]\w*)\s*=(?!=)(.+)", part, re.S)
        assert m, f"unsupported assignment {part!r}"
        out.append((m.group(1), parse_expr(m.group(2))))
    return out


# --------------------------------------------------------------------------- model
@dataclass
class Var:
    lo: int
    hi: int
    init: int
    const: bool = False


def _code(text: str | None) -> str:
    return re.sub(r"//[^\n]*", "", text or "")


def parse_declarations(text: str | None, consts: dict[str, int]) -> dict[str, Var]:
    """``const int N = e;``, ``int[lo,hi] x = e;``, ``bool b = e;`` (initially 0 /
    false when omitted); anything else (clocks, channels, arrays...) is refused."""
    out: dict[str, Var] = {}

    def value(text: str) -> int:
        return compile_expr(parse_expr(text), lambda t: lambda s: consts[t[1]])(((), ()))

    for stmt in (s.strip() for s in _code(text).split(";")):
        if not stmt:
            continue
        m = re.fullmatch(r"(const\s+int|int\s*\[([^,\]]+),([^\]]+)\]|bool)\s+([A-Za-z_]\w*)"
                         r"(?:\s*=\s*(.+))?", stmt, re.S)
        assert m, f"unsupported declaration {stmt!r}"
        kind, lo, hi, name, init = m.groups()
        v = value(init) if init else 0
        if kind.startswith("const"):
            assert init, stmt
            consts[name] = v
            out[name] = Var(v, v, v, const=True)
        elif kind == "bool":
            out[name] = Var(0, 1, int(bool(v)))
        else:
            out[name] = Var(value(lo), value(hi), v)
        assert out[name].lo <= out[name].init <= out[name].hi, stmt
    return out


@dataclass
class Transition:
    target: str
    guard: Expr
    assign: list[tuple[int, Var, Expr]]      # slot, its variable, the right-hand side


class Model:
    """A UPPAAL network without clocks, run by its interleaving semantics."""

    def __init__(self, xml_text: str):
        root = ET.fromstring(xml_text.split("\n", 2)[2] if xml_text.startswith("<?xml")
                             else xml_text)
        assert root.tag == "nta"
        self.consts: dict[str, int] = {}
        self.globals = parse_declarations(root.findtext("declaration"), self.consts)
        templates = {t.findtext("name"): t for t in root.findall("template")}
        system = _code(root.findtext("system"))
        inst = dict(re.findall(r"([A-Za-z_]\w*)\s*=\s*([A-Za-z_]\w*)\s*\(\s*\)\s*;", system))
        self.names = [p.strip() for p in re.search(r"system\s+([^;]+);", system)[1].split(",")]
        tpls = [templates[inst.get(p, p)] for p in self.names]
        self.locals = [parse_declarations(t.findtext("declaration"), dict(self.consts))
                       for t in tpls]
        self.slots = {v: i for i, v in enumerate(self.globals)}
        for p, local in zip(self.names, self.locals, strict=True):
            self.slots |= {f"{p}.{v}": len(self.slots) + i for i, v in enumerate(local)}
        self.locnames = [{loc.findtext("name"): loc.get("id") for loc in t.findall("location")}
                         for t in tpls]
        self.out = [self._transitions(i, t) for i, t in enumerate(tpls)]
        self.stated = [{loc.get("id"): compile_expr(parse_expr(m[1]), self._resolver(i))
                        for loc in t.findall("location")
                        if (m := re.match(r"invariant (.+?), checked",
                                          loc.findtext("label[@kind='comments']") or ""))}
                       for i, t in enumerate(tpls)]   # invariants stated in comments
        self.init = (tuple(t.find("init").get("ref") for t in tpls),
                     tuple(v.init for v in self.globals.values())
                     + tuple(v.init for local in self.locals for v in local.values()))
        q = root.find("queries/query/formula").text.strip()
        assert q.startswith("E<>"), q
        self.query = compile_expr(parse_expr(q[3:]), self._resolver(None))
        self.memo: dict = {}

    def _resolver(self, proc: int | None) -> Callable[[Tree], Expr]:
        """Names: the process's locals, then globals (constants folded); ``P.loc``:
        whether process P is in location loc."""
        def resolve(tree: Tree) -> Expr:
            if tree[0] == "loc":
                i = self.names.index(tree[1])
                lid = self.locnames[i][tree[2]]
                return lambda s: int(s[0][i] == lid)
            name = tree[1]
            if name in self.consts:
                return lambda s, v=self.consts[name]: v
            k = self.slot(proc, name)[0]
            return lambda s: s[1][k]
        return resolve

    def slot(self, proc: int | None, name: str) -> tuple[int, Var]:
        if proc is not None and name in self.locals[proc]:
            return self.slots[f"{self.names[proc]}.{name}"], self.locals[proc][name]
        return self.slots[name], self.globals[name]

    def _transitions(self, i: int, tpl: ET.Element) -> dict[str, list[Transition]]:
        assert tpl.find("parameter") is None
        for loc in tpl.findall("location"):
            assert loc.find("committed") is None and loc.find("urgent") is None
            assert {lab.get("kind") for lab in loc.findall("label")} <= {"comments"}
        resolve = self._resolver(i)
        out: dict[str, list[Transition]] = {loc.get("id"): [] for loc in tpl.findall("location")}
        for tr in tpl.findall("transition"):
            labels = {lab.get("kind"): lab.text for lab in tr.findall("label")}
            assert set(labels) <= {"guard", "assignment", "comments"}, labels
            assign = []
            for name, rhs in parse_assignments(labels.get("assignment")):
                slot, var = self.slot(i, name)
                assert not var.const, name
                assign.append((slot, var, compile_expr(rhs, resolve)))
            out[tr.find("source").get("ref")].append(Transition(
                tr.find("target").get("ref"),
                compile_expr(parse_expr(labels.get("guard") or "true"), resolve), assign))
        return out

    # ----------------------------------------------------------------- semantics
    def successors(self, s: State):
        """One enabled edge of one process: its assignments left to right, each read
        in the state the previous ones left; out of range is an error."""
        locs, vals = s
        for i, out in enumerate(self.out):
            for tr in out[locs[i]]:
                if not tr.guard(s):
                    continue
                new = list(vals)
                for slot, var, rhs in tr.assign:
                    v = rhs((locs, new))
                    assert var.lo <= v <= var.hi, f"assignment out of range: {v}"
                    new[slot] = v
                yield locs[:i] + (tr.target,) + locs[i + 1:], tuple(new)

    def states(self):
        """Every reachable state, depth-first."""
        seen, todo = {self.init}, [self.init]
        while todo:
            s = todo.pop()
            yield s
            for n in self.successors(s):
                if n not in seen:
                    seen.add(n)
                    todo.append(n)

    def reachable(self) -> bool:
        """Whether ``E<> query`` holds."""
        return any(self.query(s) for s in self.states())

    def value(self, s: State, name: str) -> int:
        return s[1][self.slots[name]]

    def segment(self, s: State, letter: dict[str, int]) -> tuple[frozenset, bool]:
        """The states where the step from ``s`` ends (global ``t`` has changed), on runs
        that set the propositions to ``letter`` (checked when ``turn`` becomes 1, the
        turn after Env's choices), and whether the query holds on the way."""
        key = (s, tuple(sorted(letter.items())))
        if key not in self.memo:
            t0 = self.value(s, "t")
            ends, hit, seen, todo = set(), False, {s}, [s]
            while todo:
                for n in self.successors(todo.pop()):
                    if n in seen or self.value(n, "turn") == 1 and any(
                            self.value(n, p) != v for p, v in letter.items()):
                        continue
                    seen.add(n)
                    hit = hit or bool(self.query(n))
                    (ends.add if self.value(n, "t") != t0 else todo.append)(n)
            self.memo[key] = frozenset(ends), hit
        return self.memo[key]


# --------------------------------------------------------------------------- oracle
def _traces(props: list[str], length: int) -> list[tuple[tuple[int, ...], ...]]:
    """Every trace of ``length`` samples over ``props``: per sample, the 0/1 bits."""
    return list(itertools.product(itertools.product([0, 1], repeat=len(props)),
                                  repeat=length))


def monitor(f, props: list[str], traces, dt: float = 1.0) -> Iterable[bool]:
    """The monitor's verdict (robustness > 0 at step 0) on each trace. A formula with
    no unbounded operator only reads samples 0..h, so its verdicts on all traces are
    read off one robustness signal over their concatenation, at each trace's first
    sample; one with an unbounded operator (whose window ends with the trace) is
    monitored trace by trace."""
    def trace(samples) -> Trace:
        return Trace.from_arrays(dt=dt, **{p: np.array([s[i] for s in samples], float)
                                          for i, p in enumerate(props)})
    text = to_text(f)
    if re.search(r"\b[FGUR](?!\[)", text) or "inf" in text:
        return (robustness(f, trace(tr)) > 0 for tr in traces)
    length = len(traces[0])
    assert horizon_steps(f, dt) < length
    sig = robustness_signal(f, trace([s for tr in traces for s in tr]))
    return [bool(sig[j * length] > 0) for j in range(len(traces))]


def satisfiable(f, props: list[str], H: int) -> bool:
    """Some trace of H + 1 samples over ``props`` (0/1) has robustness > 0."""
    return any(monitor(f, props, _traces(props, H + 1)))


def model_of(text: str, H: int) -> Model:
    return Model(to_uppaal(translate(parse_formula(text, "MTL")), H))


def _props(text: str) -> list[str]:
    return sorted(set(re.findall(r"\b[pqr]\b", text)))


# --------------------------------------------------------------------------- tests
def test_issue_example_unsatisfiable_is_unreachable_and_satisfiable_reachable():
    """The issue's formula: the old export's query was reachable at the first edge."""
    for H in (5, 7):
        assert not model_of("G[0,5] p & G[0,5] !p", H).reachable()
        assert model_of("G[0,5] p | G[0,5] !p", H).reachable()
        assert model_of("G[0,5] p & F[0,5] q", H).reachable()
    assert not model_of("F[0,2] (p & !p)", 2).reachable()
    assert not model_of("false", 0).reachable()
    assert model_of("true", 0).reachable()


def test_automaton_command_writes_the_satisfiability_model(tmp_path, capsys):
    for text, expected in [("G[0,5] p & G[0,5] !p", False), ("F[0,3] p & G[0,3] !q", True)]:
        xml = tmp_path / "m.xml"
        assert main(["automaton", "--formula", text, "--uppaal", str(xml),
                     "--horizon", "6"]) == 0
        assert Model(xml.read_text()).reachable() is expected
    assert "network for" in capsys.readouterr().out


@pytest.mark.parametrize("text", ["F[1,3] p", "G[0,2] p", "p U[0,2] q", "F p", "p U q",
                                  "p R[1,2] q", "G[0,3] F[0,1] p"])
def test_stated_invariants_hold_at_every_step(text):
    """A location's invariant (stated in its comment) holds at every step boundary
    (turn 0) of every reachable state with the process in it."""
    model = model_of(text, horizon_steps(parse_formula(text, "MTL"), 1) + 2)
    checked = 0
    for s in model.states():
        if model.value(s, "turn") != 0:
            continue
        for i, inv in enumerate(model.stated):
            if s[0][i] in inv:
                assert inv[s[0][i]](s), (text, model.names[i], s)
                checked += 1
    assert checked > 0


FIXED = [
    "F[0,2] p", "F[1,3] p", "F[2,2] p", "F p", "G[0,2] p", "G[1,2] p", "G p",
    "p U[0,2] q", "p U[1,3] q", "p U q", "p R[0,2] q", "p R[1,2] q", "p R q", "X p",
    "!(p U[0,1] q)", "G F[0,2] p", "F G[0,1] p", "G (p U[0,1] q)", "(!q U p) & F q",
    "F[1,2] p & F[0,1] q", "G F p", "(p U q) | G[0,1] !p", "G[0,2] (p | F[0,1] q)",
    "F[0,2] (p & F[0,1] q)", "G[0,2] p & F[0,2] !p", "p R (F[0,1] q)",
]


def _accepts_each(model: Model, f, props: list[str], H: int, dt: float = 1.0) -> int:
    """Compare, on every trace over ``props`` of H + 1 samples, the model run on that
    trace (``Model.segment`` step by step) with the monitor; returns the number of
    traces."""
    names = {p: f"p_{p}" for p in props if f"p_{p}" in model.globals}
    traces = _traces(props, H + 1)
    runs = {(): ({model.init}, bool(model.query(model.init)))}

    def run(prefix):          # memoised by prefix: traces sharing one share the work
        if prefix not in runs:
            states, hit = run(prefix[:-1])
            letter = {names[p]: b for p, b in zip(props, prefix[-1], strict=True)
                      if p in names}
            nxt: set = set()
            for s in states:
                ends, h = model.segment(s, letter)
                nxt |= ends
                hit = hit or h
            runs[prefix] = nxt, hit
        return runs[prefix]

    for tr, expected in zip(traces, monitor(f, props, traces, dt), strict=True):
        assert run(tr)[1] == expected, (to_text(f), H, tr)
    return len(traces)


@pytest.mark.parametrize("text", FIXED)
def test_on_every_trace_the_model_accepts_what_the_monitor_accepts(text):
    """The model restricted to one trace reaches the query iff the monitor says
    satisfied: every trace over {p, q} of the formula's horizon + 1 and + 2 samples."""
    f = parse_formula(text, "MTL")
    h = horizon_steps(f, 1)
    for H in (h, h + 1):
        assert _accepts_each(Model(to_uppaal(translate(f), H)), f, ["p", "q"], H) == 4 ** (H + 1)


@pytest.mark.slow
@pytest.mark.parametrize("text", FIXED)
def test_on_every_longer_trace(text):
    f = parse_formula(text, "MTL")
    h = horizon_steps(f, 1)
    for H in (h + 2, h + 3):
        assert _accepts_each(Model(to_uppaal(translate(f), H)), f, ["p", "q"], H) == 4 ** (H + 1)


@pytest.mark.parametrize("text", ["F[0.5,1.5] p", "G[0,1] (p | F[0,0.5] q)", "p U[0,1] q"])
def test_bounds_in_steps_of_dt(text):
    """dt = 0.5: interval bounds become steps of dt, the monitor samples every dt."""
    f = parse_formula(text, "MTL")
    H = horizon_steps(f, 0.5)
    assert _accepts_each(Model(to_uppaal(translate(f, 0.5), H, 0.5)), f, ["p", "q"], H,
                         0.5) == 4 ** (H + 1)


def _random_formula(rng: random.Random, depth: int) -> str:
    """Random MTL text over p, q, r with windows in 0..2 (some unbounded)."""
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(["p", "q", "r", "!p", "!q", "p", "q"])
    k = rng.random()

    def win() -> str:
        if rng.random() < 0.1:
            return ""
        a = rng.randint(0, 2)
        return f"[{a},{a + rng.randint(0, 2)}]"
    sub = lambda: _random_formula(rng, depth - 1)  # noqa: E731
    if k < 0.18:
        return f"F{win()} ({sub()})"
    if k < 0.36:
        return f"G{win()} ({sub()})"
    if k < 0.46:
        return f"({sub()}) U{win()} ({sub()})"
    if k < 0.54:
        return f"({sub()}) R{win()} ({sub()})"
    if k < 0.62:
        return f"!({sub()})"
    if k < 0.68:
        return f"X ({sub()})"
    return f"({sub()}) {rng.choice(['&', '|', '&'])} ({sub()})"


def _mutate(rng: random.Random, text: str) -> str:
    """``text`` with one window or one proposition changed."""
    spots = [m for m in re.finditer(r"\[(\d),(\d)\]|\b[pqr]\b", text)]
    m = rng.choice(spots)
    if m[0].startswith("["):
        lo = rng.randint(0, 2)
        new = f"[{lo},{lo + rng.randint(0, 2)}]"
    else:
        new = rng.choice(["p", "q", "!p"])
    return text[:m.start()] + new + text[m.end():]


def _candidate(rng: random.Random) -> str:
    """A random formula; a third are ``A & !A'`` with A' a mutation of A and a third
    conjunctions of formulas over p alone, so that many are unsatisfiable."""
    k = rng.random()
    if k < 0.33:
        return _random_formula(rng, 3)
    if k < 0.66:
        a = _random_formula(rng, 2)
        return f"({a}) & !({_mutate(rng, a)})"
    return " & ".join(f"({_random_formula(rng, 2).replace('q', 'p').replace('r', 'p')})"
                      for _ in range(rng.randint(2, 3)))


def _check_random(seed: int, count: int, traces: int, each: int = 0) -> tuple[int, int]:
    """``count`` random formulas with at most 2**``traces`` traces of H + 1 samples
    (H the horizon or one more): the query's answer against the monitor's; for the
    first ``each`` of them, with at most 2**10 traces, also the run on every trace
    against the monitor's verdict."""
    rng = random.Random(seed)
    sat = unsat = 0
    while sat + unsat < count:
        text = _candidate(rng)
        f = parse_formula(text, "MTL")
        H = horizon_steps(f, 1) + rng.randint(0, 1)
        props = _props(text)
        if len(props) * (H + 1) > traces:
            continue
        try:
            net = translate(f)
        except StlplanError:          # a delayed window requested many times
            continue
        expected = satisfiable(f, props, H)
        model = Model(to_uppaal(net, H))
        assert model.reachable() == expected, (text, H)
        if sat + unsat < each and len(props) * (H + 1) <= 10:
            assert _accepts_each(model, f, props, H) == 2 ** (len(props) * (H + 1))
        sat += expected
        unsat += not expected
    return sat, unsat


def test_random_formulas_reachable_iff_satisfiable():
    """300 random formulas: the query's answer is brute-force satisfiability (and the
    first 10 accept on every trace what the monitor accepts)."""
    sat, unsat = _check_random(13, 300, 10, each=10)
    assert sat >= 60 and unsat >= 60, (sat, unsat)    # both verdicts are exercised


@pytest.mark.slow
def test_more_random_formulas_reachable_iff_satisfiable():
    sat, unsat = _check_random(2026, 1500, 14, each=300)
    assert sat >= 300 and unsat >= 300, (sat, unsat)
