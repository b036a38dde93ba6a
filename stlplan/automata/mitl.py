"""MITL (bounded fragment, discrete time) to a network of timed automata.

The translation is compositional over the formula tree in negation normal form, in
the manner of the temporal testers of Maler, Nickovic and Pnueli ("From MITL to timed
automata", FORMATS 2006) and of the per-operator automata of Zhou, Maity and Baras
("Timed automata approach for motion planning using metric interval temporal logic",
ECC 2016): one component per temporal operator, composed by synchronous product. A
component is *requested* by its parent at the steps where the parent needs the
subformula to hold, and it requests its own children in turn; a boolean operand
becomes one edge per disjunct of its disjunctive normal form (``&`` needs every
request, ``|`` picks one). In negation normal form every subformula occurs
positively, so a component only has to make sure that what was requested holds
(one-sided testers): the product accepts a word exactly when the formula holds at
step 0 (this is tested exhaustively against the monitor in tests/automata).

Semantics are the monitor's (``stlplan.logic.robustness``) at sample steps:
``F[a,b] c`` needs c at some step of [t+a, t+b]; ``G[a,b] c`` at every one;
``p U[a,b] q`` needs q at some w in [t+a, t+b] and p on [t, w); ``p R[a,b] q`` needs q
at every w in [t+a, t+b] not released by p at a step of [t, w). An unbounded operator
means "within the horizon": witnesses at steps w <= H - h, with h the horizon of its
operand(s) (``stlplan.logic.horizon``); the guards say ``t <= H-h`` on the global
clock. ``X c`` is ``F[1,1] c`` (one step).

A component requested once (under boolean operators, the operand of F, the right
side of U, the left side of R) needs one clock, reset at the request. A component
requested at many steps (under G, the left side of U, the right side of R) needs, for
a window starting at 0, still one clock: the age of the oldest pending request for F
and U (a witness discharges every pending one), of the youngest for G and R (its
window ends last). A many-times-requested operator with a > 0 would need one clock
per pending request; this translation refuses it with an error.

Bounds are in steps of ``dt`` (``Interval.steps`` refuses non-multiples).
"""

from __future__ import annotations

from dataclasses import dataclass

from stlplan.automata.timed import GLOBAL, ClockConstraint, Edge, Lit, Network, TimedAutomaton
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.printer import to_text
from stlplan.logic.rewrite import nnf

#: a disjunct of an operand: literals that must hold and components to request
Term = tuple[frozenset[Lit], frozenset[str]]

IDLE, WAIT, ACT, INIT, RUN = "idle", "wait", "act", "init", "run"


def _c(clock: str, op: str, bound: int, horizon: bool = False) -> ClockConstraint:
    return ClockConstraint(clock, op, bound, horizon)  # type: ignore[arg-type]


@dataclass
class _Builder:
    dt: float
    components: list[TimedAutomaton]
    count: int = 0

    def fresh(self, kind: str) -> str:
        self.count += 1
        return f"{kind}{self.count}"

    def reserve(self, kind: str) -> tuple[str, int]:
        """Reserve a fresh component name and its slot, before the operands are translated.

        So that a parent is listed before its children.
        """
        self.components.append(None)  # type: ignore[arg-type]
        return self.fresh(kind), len(self.components) - 1

    # ---------------------------------------------------------------- operands
    def terms(self, f: ast.Formula, multi: bool) -> list[Term]:
        """Translate operand ``f`` to its disjunctive normal form, temporal parts as components.

        Temporal subformulas become components (requested ``multi``-ply or once).
        """
        match f:
            case ast.Const(v):
                return [(frozenset(), frozenset())] if v else []
            case ast.Prop() | ast.InRegion():
                return [(frozenset({Lit(f, True)}), frozenset())]
            case ast.Not(ast.Prop() | ast.InRegion() as a):
                return [(frozenset({Lit(a, False)}), frozenset())]
            case ast.Or(args):
                return _dedupe([t for a in args for t in self.terms(a, multi)])
            case ast.And(args):
                out: list[Term] = [(frozenset(), frozenset())]
                for g in args:
                    out = [(l1 | l2, c1 | c2) for l1, c1 in out for l2, c2 in self.terms(g, multi)
                           if not _contradicts(l1 | l2)]
                return _dedupe(out)
            case ast.Next(c):
                name = self.eventually(ast.Eventually(ast.Interval(self.dt, self.dt), c,
                                                      loc=f.loc), multi)
                return [(frozenset(), frozenset({name}))]
            case ast.Eventually():
                return [(frozenset(), frozenset({self.eventually(f, multi)}))]
            case ast.Always():
                return [(frozenset(), frozenset({self.always(f, multi)}))]
            case ast.Until():
                return [(frozenset(), frozenset({self.until(f, multi)}))]
            case ast.Release():
                return [(frozenset(), frozenset({self.release(f, multi)}))]
        raise StlplanError(
            f"the automata backend translates formulas over propositions and regions; "
            f"{to_text(f)!r} is not one (MITL/MTL: in(R), F, G, U, R, X, !, &, |)", f.loc)

    def window(self, f, multi: bool) -> tuple[int, int | None]:
        a, b = f.interval.steps(self.dt)
        if multi and a > 0:
            raise StlplanError(
                f"{to_text(f)!r} is needed at many steps (it sits under G, the left side of "
                f"U or the right side of R) and its interval starts at {f.interval.lo:g} > 0: "
                "that needs a clock per pending request, which this translation does not "
                "build; start the interval at 0 or move the operator out", f.loc)
        return a, b

    def add(self, name: str, f: ast.Formula, locations, edges: list[Edge], accepting,
            invariants, clocks=("x",)) -> str:
        clocks = tuple(c for c in clocks if any(
            c2.clock == c for e in edges for c2 in e.guard) or any(
            c2.clock == c for g in invariants.values() for c2 in g))
        edges = [e if not e.resets else Edge(e.source, e.target, e.guard, e.label, e.request,
                                             e.emits, e.resets & frozenset(clocks))
                 for e in edges]
        children = tuple(sorted({c for e in edges for c in e.emits}))
        self.components.append(TimedAutomaton(
            name, to_text(f), tuple(locations), IDLE, clocks, tuple(edges),
            frozenset(accepting), dict(invariants), children))
        return name

    # ---------------------------------------------------------------- operators
    def eventually(self, f: ast.Eventually, multi: bool) -> str:
        name, slot = self.reserve("F")
        a, b = self.window(f, multi)
        c_terms = self.terms(f.child, multi)
        x = "x"
        dl = [_c(GLOBAL, "<=", horizon_steps(f.child, self.dt), True)] if b is None else []
        win = ([_c(x, ">=", a)] if a > 0 else []) + ([_c(x, "<=", b)] if b is not None else []) \
            + dl
        e = [Edge(IDLE, IDLE, request=False)]
        if a == 0:
            e += [Edge(IDLE, IDLE, tuple(dl), lab, True, em) for lab, em in c_terms]
        if not (a == 0 and b == 0):
            e.append(Edge(IDLE, WAIT, request=True, resets=frozenset({x})))
            e += [Edge(WAIT, IDLE, tuple(win), lab, None, em) for lab, em in c_terms]
            e.append(Edge(WAIT, WAIT))
        inv = {WAIT: (_c(x, "<=", b),) if b is not None else tuple(dl)}
        self._place(slot, name, f, (IDLE, WAIT), e, {IDLE}, inv)
        return name

    def always(self, f: ast.Always, multi: bool) -> str:
        name, slot = self.reserve("G")
        a, b = self.window(f, multi)
        c_terms = self.terms(f.child, multi or a != b)
        x = "x"
        e = [Edge(IDLE, IDLE, request=False)]
        if b is None:
            dl = _c(GLOBAL, "<=", horizon_steps(f.child, self.dt), True)
            late = _c(GLOBAL, ">", horizon_steps(f.child, self.dt), True)
            if a == 0:
                e += [Edge(IDLE, ACT, (dl,), lab, True, em) for lab, em in c_terms]
                e.append(Edge(IDLE, ACT, (late,), request=True))
                e += [Edge(ACT, ACT, (dl,), lab, None, em) for lab, em in c_terms]
                e.append(Edge(ACT, ACT, (late,)))
            else:
                e.append(Edge(IDLE, ACT, request=True, resets=frozenset({x})))
                e.append(Edge(ACT, ACT, (_c(x, "<", a),)))
                e += [Edge(ACT, ACT, (_c(x, ">=", a), dl), lab, None, em) for lab, em in c_terms]
                e.append(Edge(ACT, ACT, (_c(x, ">=", a), late)))
            self._place(slot, name, f, (IDLE, ACT), e, {IDLE, ACT}, {})
            return name
        if a == 0 and b == 0:
            e += [Edge(IDLE, IDLE, (), lab, True, em) for lab, em in c_terms]
            self._place(slot, name, f, (IDLE,), e, {IDLE}, {})
            return name
        if a == 0:
            e += [Edge(IDLE, ACT, (), lab, True, em, frozenset({x})) for lab, em in c_terms]
        else:
            e.append(Edge(IDLE, ACT, request=True, resets=frozenset({x})))
            e.append(Edge(ACT, ACT, (_c(x, "<", a),)))
        req = False if multi else None
        lo = [_c(x, ">=", a)] if a > 0 else []
        e += [Edge(ACT, ACT, tuple(lo + [_c(x, "<", b)]), lab, req, em) for lab, em in c_terms]
        e += [Edge(ACT, IDLE, (_c(x, "==", b),), lab, req, em) for lab, em in c_terms]
        if multi:   # a new request restarts the window (the youngest one ends last)
            e += [Edge(ACT, ACT, (), lab, True, em, frozenset({x})) for lab, em in c_terms]
        self._place(slot, name, f, (IDLE, ACT), e, {IDLE}, {ACT: (_c(x, "<=", b),)})
        return name

    def until(self, f: ast.Until, multi: bool) -> str:
        name, slot = self.reserve("U")
        a, b = self.window(f, multi)
        p_terms = self.terms(f.lhs, True)
        q_terms = self.terms(f.rhs, multi)
        x = "x"
        h = max(horizon_steps(f.lhs, self.dt), horizon_steps(f.rhs, self.dt))
        dl = [_c(GLOBAL, "<=", h, True)] if b is None else []
        win = ([_c(x, ">=", a)] if a > 0 else []) + ([_c(x, "<=", b)] if b is not None else []) \
            + dl
        e = [Edge(IDLE, IDLE, request=False)]
        if a == 0:
            e += [Edge(IDLE, IDLE, tuple(dl), lab, True, em) for lab, em in q_terms]
        if b != 0:
            e += [Edge(IDLE, WAIT, (), lab, True, em, frozenset({x})) for lab, em in p_terms]
            e += [Edge(WAIT, IDLE, tuple(win), lab, None, em) for lab, em in q_terms]
            e += [Edge(WAIT, WAIT, (), lab, None, em) for lab, em in p_terms]
        inv = {WAIT: (_c(x, "<=", b),) if b is not None else tuple(dl)}
        self._place(slot, name, f, (IDLE, WAIT), e, {IDLE}, inv)
        return name

    def release(self, f: ast.Release, multi: bool) -> str:
        name, slot = self.reserve("R")
        a, b = self.window(f, multi)
        p_terms = self.terms(f.lhs, multi)
        q_terms = self.terms(f.rhs, True)
        qp = _dedupe([(l1 | l2, c1 | c2) for l1, c1 in q_terms for l2, c2 in p_terms
                      if not _contradicts(l1 | l2)])
        x = "x"
        X = frozenset({x})
        e = [Edge(IDLE, IDLE, request=False)]
        if b is None:
            h = max(horizon_steps(f.lhs, self.dt), horizon_steps(f.rhs, self.dt))
            dl, late = _c(GLOBAL, "<=", h, True), _c(GLOBAL, ">", h, True)
            if a == 0:
                e += [Edge(IDLE, IDLE, (dl,), lab, True, em) for lab, em in qp]
                e += [Edge(IDLE, ACT, (dl,), lab, True, em) for lab, em in q_terms]
                e.append(Edge(IDLE, IDLE, (late,), request=True))
                win: list[ClockConstraint] = []
            else:
                e += [Edge(IDLE, IDLE, (), lab, True, em) for lab, em in p_terms]
                e.append(Edge(IDLE, ACT, request=True, resets=X))
                early = (_c(x, "<", a),)
                e += [Edge(ACT, IDLE, early, lab, None, em) for lab, em in p_terms]
                e.append(Edge(ACT, ACT, early))
                win = [_c(x, ">=", a)]
            e += [Edge(ACT, IDLE, tuple(win + [dl]), lab, None, em) for lab, em in qp]
            e += [Edge(ACT, ACT, tuple(win + [dl]), lab, None, em) for lab, em in q_terms]
            e.append(Edge(ACT, IDLE, tuple(win + [late])))
            self._place(slot, name, f, (IDLE, ACT), e, {IDLE, ACT}, {})
            return name
        if a == 0 and b == 0:
            e += [Edge(IDLE, IDLE, (), lab, True, em) for lab, em in q_terms]
            self._place(slot, name, f, (IDLE,), e, {IDLE}, {})
            return name
        if a == 0:
            e += [Edge(IDLE, IDLE, (), lab, True, em) for lab, em in qp]
            e += [Edge(IDLE, ACT, (), lab, True, em, X) for lab, em in q_terms]
        else:
            e += [Edge(IDLE, IDLE, (), lab, True, em) for lab, em in p_terms]
            e.append(Edge(IDLE, ACT, request=True, resets=X))
            early = (_c(x, "<", a),)
            e += [Edge(ACT, IDLE, early, lab, None, em) for lab, em in p_terms]
            e.append(Edge(ACT, ACT, early))
        req = False if multi else None
        lo = [_c(x, ">=", a)] if a > 0 else []
        e += [Edge(ACT, IDLE, tuple(lo + [_c(x, "<", b)]), lab, req, em) for lab, em in qp]
        e += [Edge(ACT, ACT, tuple(lo + [_c(x, "<", b)]), lab, req, em) for lab, em in q_terms]
        e += [Edge(ACT, IDLE, (_c(x, "==", b),), lab, req, em) for lab, em in q_terms]
        if multi:   # a new request: q now, and the window restarts
            e += [Edge(ACT, IDLE, (), lab, True, em) for lab, em in qp]
            e += [Edge(ACT, ACT, (), lab, True, em, X) for lab, em in q_terms]
        self._place(slot, name, f, (IDLE, ACT), e, {IDLE}, {ACT: (_c(x, "<=", b),)})
        return name

    def _place(self, slot, name, f, locations, edges, accepting, invariants) -> None:
        self.add(name, f, locations, edges, accepting, invariants)
        self.components[slot] = self.components.pop()


def _contradicts(lits: frozenset[Lit]) -> bool:
    return any(Lit(lit.atom, not lit.positive) in lits for lit in lits)


def _dedupe(terms: list[Term]) -> list[Term]:
    """Drop repeated disjuncts and those implied by another (a superset of its needs)."""
    uniq = list(dict.fromkeys(terms))
    return [t for t in uniq if not any(
        o != t and o[0] <= t[0] and o[1] <= t[1] for o in uniq)]


def translate(formula: ast.Formula, dt: float = 1.0) -> Network:
    """Translate ``formula`` into a network of timed automata, one component per operator.

    Component 0, ``phi``, requests the whole formula at step 0 (module docstring).

    Parameters
    ----------
    formula : Formula
        A formula over region membership and propositions (bounded fragment of MITL;
        unbounded operators within the horizon).
    dt : float, default 1.0
        Time step: interval bounds become clock constants in steps of ``dt``.

    Returns
    -------
    Network
        The components, root first, every parent before its children.

    Raises
    ------
    StlplanError
        For what the translation does not cover (real-valued predicates, a delayed window
        under G).

    References
    ----------
    Maler, Nickovic, Pnueli, "From MITL to timed automata", FORMATS 2006; Zhou, Maity,
    Baras, ECC 2016.
    """
    f = nnf(formula)
    b = _Builder(dt, [])
    b.components.append(None)  # type: ignore[arg-type]
    terms = b.terms(f, False)
    e = [Edge(INIT, RUN, (_c(GLOBAL, "==", 0),), lab, None, em) for lab, em in terms]
    e.append(Edge(RUN, RUN))
    b.components[0] = TimedAutomaton(
        "phi", to_text(f), (INIT, RUN), INIT, (), tuple(e), frozenset({RUN}), {},
        tuple(sorted({c for x in e for c in x.emits})))
    return Network(to_text(formula), tuple(b.components))
