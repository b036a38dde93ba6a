"""Formula and dynamics to MILP rows (Raman et al. 2014; Zhou, Maity, Baras 2015).

One robustness variable rho is shared by the whole formula, as in stlpy; each
subformula phi of the negation normal form gets an activation s_phi[t] in [0, 1] per
sample, meaning "phi holds at t with margin rho". The formula occurs only positively
in NNF, so one-sided rows suffice: ``s_and <= s_child`` needs no binary; an ``|`` of n
children gets n binaries z_i <= s_child_i with s_or <= sum z_i; an atom's rows read
``margin(x_t) >= rho - M (1 - s)``. Subformulas are memoised by structure, so one that
occurs twice is encoded once. Every big-M is sized for its own row and sample from
interval bounds: the reachable interval of each state at that sample (``AgentVars.lo``
/ ``hi``, propagated from the fixed start through the dynamics and the input bounds,
within the workspace and state bounds), so rows near the start get small M. rho is at
least the margin, equal to it unless robustness is maximised, and bounded above by
the robustness bound of the formula itself, which lets the solver prove optimality
where it is attained.

``FormulaEncoder`` composes one part per job, each a module a reader can hold:

- stlplan/milp/disjunctions.py: ``s <= part``, ``s <= OR of parts`` (binary or the
  logarithmic Gray-code encoding of ``option disjunctions``);
- stlplan/milp/atoms.py: rows of predicates, ``in``/``!in`` regions (moving, doors,
  inter-sample safety) and ``dist``;
- stlplan/milp/bounds.py: robustness bounds by interval arithmetic (rho's bound, big-Ms);
- stlplan/milp/temporal.py: the operator recursion (``holds``), witnesses of
  eventualities and the one-witness encoding of top-level ``F``;
- stlplan/milp/flow.py: ``option disjunctions = flow``, Logic Network Flow rows for
  ``|`` and bounded ``F`` (Lin et al. 2025; on top of temporal.py's recursion);
- stlplan/milp/lazy.py: lazy avoidance's next rounds (``extend``);
- stlplan/milp/inverse.py: what reads a solution back (``Inverse``: the rho column,
  atoms' activations, avoided regions' rows for ``violations``), made by ``inverse``;
- here: the root (``root``, ``bound_rho``) and the clique rows of disjoint regions.
"""

from __future__ import annotations

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.milp.atoms import DIST_FACES, AgentVars
from stlplan.milp.cliques import maximal_cliques
from stlplan.milp.bounds import RobustnessBounds
from stlplan.milp.corridor import formula_corridor_bound
from stlplan.milp.disjunctions import DISJUNCTIONS
from stlplan.milp.flow import FlowRows
from stlplan.milp.inverse import Avoidance, Inverse, avoided
from stlplan.milp.lazy import LazyAvoidance
from stlplan.milp.model import ModelBuilder
from stlplan.mission.model import Mission

__all__ = ["DISJUNCTIONS", "DIST_FACES", "AgentVars", "FormulaEncoder"]


class FormulaEncoder(FlowRows, RobustnessBounds, LazyAvoidance):
    """Encodes NNF formulas of one mission over the agents' state variables.

    All of them share the robustness variable ``rho``.
    """

    def __init__(self, mission: Mission, mb: ModelBuilder, agents: dict[str, AgentVars],
                 intersample: bool = True, disjunctions: str = "binary",
                 margin: float = 0.0, pinned: bool = False,
                 lazy: dict[ast.Formula, np.ndarray] | None = None, relaxed_geometry: bool = False):
        """Set up rho >= ``margin`` and the encoder's state.

        With ``pinned`` (robustness not maximised) rho = margin, as the margin is all that is
        needed (every row only gets harder as rho grows), and each big-M shrinks to margin -
        (least value). ``lazy`` (lazy avoidance): encode each ``!in(R)`` atom only at the
        samples of its mask (none when absent); None encodes every sample. ``relaxed_geometry``
        turns each approximation of the geometry the other way (``AtomRows``: circles
        circumscribed where entered and inscribed where avoided, the norm's polygon of
        ``dist`` on the other side of the circle) and adds no clique rows, so that with
        margin 0 and no inter-sample rows every trajectory whose sampled robustness is
        >= 0 is a solution: the model's infeasibility is then a proof
        (``exact_check`` in stlplan/milp/planner.py).
        """
        self.m, self.mb, self.agents = mission, mb, agents
        self.margin = margin
        self.relaxed_geometry = relaxed_geometry
        self.lazy = lazy
        self.intersample = intersample
        if disjunctions not in DISJUNCTIONS:
            raise StlplanError(f"disjunctions must be one of {', '.join(DISJUNCTIONS)}, got "
                               f"{disjunctions!r}")
        self.disjunctions = disjunctions
        self.N = mission.steps
        self.dt = mission.dt
        self.times = np.arange(self.N + 1) * mission.dt
        xmin, ymin, xmax, ymax = mission.workspace.bounds()
        self.diameter = float(np.hypot(xmax - xmin, ymax - ymin))
        self.memo: dict[ast.Formula, np.ndarray] = {}
        self.bounds_memo: dict[ast.Formula, tuple[float, float]] = {}
        self.rho_ub = margin if pinned else np.inf
        self.rho = mb.add_vars(1, lb=margin, ub=self.rho_ub)[0]
        #: (indicator variables, time in time units at which each settles an eventuality)
        self.witnesses: list[tuple[np.ndarray, np.ndarray]] = []

    def root(self, f: ast.Formula) -> int:
        """Require ``f`` at t = 0 and bound rho by f's robustness bound.

        Each top-level conjunct ``F[a,b] phi`` is needed at t = 0 only, so it gets the
        tighter encoding of ``_once``; regions that cannot hold together get clique rows.

        Parameters
        ----------
        f : Formula
            The mission's formula in NNF.

        Returns
        -------
        int
            The column of rho.
        """
        self.bound_rho(f)                  # first: the big-M of every row depends on it
        for part in self._conjuncts(f):
            if (isinstance(part, ast.Eventually) and not isinstance(part.child, ast.Or)
                    and self._once(part)):       # F (p | q) keeps its flat disjunction
                continue
            self.mb.add_rows(np.array([[self.holds(part)[0]]]), 1.0, 1.0, 1.0)
        self._exclusive_regions()
        return self.rho

    def bound_rho(self, f: ast.Formula) -> None:
        """Add rho <= f's robustness bound.

        The bound is interval arithmetic over the state box (``bounds``), and where the
        top-level conjuncts keep the agent in a union of boxes on its way to a goal, the
        corridor bound (stlplan/milp/corridor.py). Every later big-M is sized by it.

        Parameters
        ----------
        f : Formula
            The formula rho is the robustness of (NNF).
        """
        hi = min(self.bounds(f)[1], formula_corridor_bound(
            self.m, self._conjuncts(f), self.dt,
            {name: self._position_box(name)[0][0] for name in self.agents},
            {name: (a.step_lo, a.step_hi) for name, a in self.agents.items()}))
        self.rho_ub = min(self.rho_ub, hi)
        self.mb.add_rows(np.array([[self.rho]]), 1.0, -np.inf, hi)

    def inverse(self) -> Inverse:
        """Return the read-back data of the model built so far (``Inverse``).

        The rho column, each atom's activations, the rows of each ``!in(R)`` atom (every
        sample, for ``violations``) and a snapshot of the lazy masks.

        Returns
        -------
        Inverse
            What the planner reads a solution back with.
        """
        atoms = {f: s for f, s in self.memo.items() if isinstance(
            f, ast.LinPred | ast.InRegion | ast.Dist) or avoided(f) is not None}
        return Inverse(self.rho, self.intersample, atoms,
                       tuple(self._avoidance(f, s) for f, s in atoms.items()
                             if isinstance(f, ast.Not)),
                       None if self.lazy is None else dict(self.lazy))

    def _avoidance(self, f: ast.Not, s: np.ndarray) -> Avoidance:
        """Return the data of the rows of ``f`` = ``!in(R)`` at every sample (``_region``)."""
        atom = avoided(f)
        assert atom is not None
        region, agent = self.m.regions[atom.region], self._who(atom.agent)
        A, b_t, present = self._shape_rows(region, atom.buffer, inside=False)
        # a region never present has no rows (and needs no bulge: ``_between`` refuses
        # an infinite one, as the rows would)
        between, extra = (self._between(region, agent, A) if present.any()
                          else (False, np.zeros(len(A))))
        px, py = self._position(agent)
        return Avoidance(f, s, px, py, A, b_t, present, between, extra)

    def _exclusive_regions(self) -> None:
        """Add clique rows sum_i s_i(t) <= 1 over pairwise disjoint regions of one agent.

        Disjoint as closed sets, with any positive buffer: no sample is in two of them with
        robustness >= margin >= 0 (a negative margin gets none). Valid since every activation
        is only ever an upper bound for what relies on it, so a plan that needs at most one
        of them true at t can set the others to 0.
        """
        atoms = [f for f in self.memo if isinstance(f, ast.InRegion)
                 and self.m.regions[f.region].velocity is None]
        if self.margin < 0 or self.relaxed_geometry or len(atoms) < 2:
            return
        shapes = [self.m.regions[f.region].shape.polygon.buffer(max(f.buffer, 0.0))
                  for f in atoms]
        edges = [(i, j) for i in range(len(atoms)) for j in range(i)
                 if atoms[i].agent == atoms[j].agent and shapes[i].disjoint(shapes[j])]
        for clique in maximal_cliques(len(atoms), edges):
            if len(clique) >= 2:
                cols = np.column_stack([self.memo[atoms[i]] for i in clique])
                self.mb.add_rows(cols, 1.0, -np.inf, 1.0)
