"""What a communication graph guarantees for consensus and formations.

What a communication graph guarantees for the consensus family of
``stlplan.control.consensus`` and the formation scheme of ``stlplan.control.formation``
(Ren and Beard, *Distributed Consensus in Multi-vehicle Cooperative Control*, 2008; seed 004).

Conventions: ``adjacency[i, j] = 1`` when vehicle i receives vehicle j's state
(``stlplan.control.network``), L = D - A with D the in-degrees. Rates are in 1/s
(1/time unit).

- First order, x' = -L x: consensus for every initial state iff the graph has a
  directed spanning tree; the disagreement then decays like exp(-rho t) with
  rho = min Re(mu) over the nonzero eigenvalues mu of L (``first_order_rate``).
- Second order with relative damping, x'' = -L x - gamma L x': for each eigenvalue mu
  of -L (Ren's convention) the two modes are
  lambda = (gamma mu +- sqrt(gamma^2 mu^2 + 4 mu)) / 2 (``second_order_eigenvalues``).
  With a spanning tree, consensus iff every nonzero mu gives Re(lambda) < 0, i.e.
  gamma > gamma_bar, gamma_bar^2 = max Im(a)^2 / (Re(a) |a|^2) over the nonzero
  eigenvalues a of L (Yu, Chen, Cao, Automatica 2010; derived in ``critical_gamma``);
  gamma_bar = 0 for an undirected graph (real eigenvalues).
- Tracking a reference xi_r known to the leaders (E = diag(leader)): the estimation law
  with the neighbours' derivatives gives (L + E)(xi' - xi_r' + gamma (xi - xi_r)) = 0,
  so the estimation error decays exactly at rate gamma when L + E is nonsingular, which
  holds iff every vehicle is reached from some leader (``leaders_reach_all``).
- Switching graphs: consensus iff the union over every interval of length T (each
  topology held at least a dwell time) has a directed spanning tree (Ren and Beard,
  IEEE TAC 2005); ``union_spanning_tree`` checks it on a realised schedule.
- A uniform communication delay tau on a fixed undirected graph, x' = -k L x(t - tau):
  consensus iff tau < pi / (2 k lambda_max(L)) (Olfati-Saber and Murray, IEEE TAC 49(9),
  2004, Theorem 10; ``delay_bound``). No bound is claimed for other cases (leaders,
  second order, directed or switching graphs): there a delay voids the guarantee.

``guarantee`` returns a ``ConsensusReport``: the figures and a verdict with its reason,
used by ``stlplan formation`` (as ``stlplan coordinate`` reports its network).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stlplan.control.network import has_spanning_tree, laplacians, spanning_tree_roots

#: below this an eigenvalue counts as zero (Laplacians of 0/1 graphs of up to ~1000 nodes)
ZERO = 1e-9


def eig_laplacian(adjacency: np.ndarray) -> np.ndarray:
    """Return the eigenvalues of L = D - A, sorted by real part (the first is 0).

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The complex eigenvalues of L (1/s for x' = -L x), in increasing real part.
    """
    mu = np.linalg.eigvals(laplacians(adjacency))
    return mu[np.argsort(mu.real, kind="stable")]


def nonzero(mu: np.ndarray) -> np.ndarray:
    """Return the eigenvalues with |mu| > ZERO.

    Parameters
    ----------
    mu : numpy.ndarray
        Eigenvalues (complex).

    Returns
    -------
    numpy.ndarray
        Those with modulus above ``ZERO``, in the given order.
    """
    return mu[np.abs(mu) > ZERO]


def first_order_rate(adjacency: np.ndarray) -> float:
    """Return the first-order consensus rate rho (1/s).

    rho: the disagreement of x' = -L x decays like exp(-rho t); the smallest real
    part of a nonzero Laplacian eigenvalue when the graph has a spanning tree (the
    zero eigenvalue is then simple), else 0 (no consensus).

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.

    Returns
    -------
    float
        rho, 1/s: 0 without a spanning tree, inf for a single vehicle (no nonzero
        eigenvalue).
    """
    agents = tuple(str(i) for i in range(len(adjacency)))
    if not has_spanning_tree(adjacency, agents):
        return 0.0
    nz = nonzero(eig_laplacian(adjacency))
    return float(nz.real.min()) if len(nz) else math.inf


def second_order_eigenvalues(mu: np.ndarray | complex, gamma: float) -> np.ndarray:
    """Return Ren's modes of second-order consensus for Laplacian eigenvalues.

    Ren's modes of x'' = -L x - gamma L x' for eigenvalues ``mu`` of -L:
    lambda = (gamma mu +- sqrt(gamma^2 mu^2 + 4 mu)) / 2, shape (..., 2).

    Parameters
    ----------
    mu : numpy.ndarray or complex
        Eigenvalues of -L (Ren's convention), 1/s^2; any shape.
    gamma : float
        Relative damping gain, s.

    Returns
    -------
    numpy.ndarray, shape mu.shape + (2,)
        The two modes lambda (complex, 1/s) of each eigenvalue.
    """
    mu = np.asarray(mu, complex)
    root = np.sqrt(gamma ** 2 * mu ** 2 + 4 * mu)
    return np.stack([(gamma * mu + root) / 2, (gamma * mu - root) / 2], axis=-1)


def critical_gamma(adjacency: np.ndarray) -> float:
    """Return the critical gamma of second-order consensus.

    gamma_bar: x'' = -L x - gamma L x' reaches consensus iff gamma > gamma_bar (given
    a spanning tree). A mode crosses the imaginary axis at lambda = i w when
    a (1 + i gamma w) = w^2 for the eigenvalue a = p + i q of L, which gives
    gamma^2 = q^2 / (p |a|^2); larger gamma is stable (lambda -> -gamma a, -1/gamma).

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.

    Returns
    -------
    float
        gamma_bar, s: 0 without nonzero eigenvalues (and for an undirected graph), inf
        when some nonzero eigenvalue has a non-positive real part.
    """
    nz = nonzero(eig_laplacian(adjacency))
    if not len(nz):
        return 0.0
    p, q = nz.real, nz.imag
    if np.any(p <= ZERO):
        return math.inf
    return float(np.sqrt(np.max(q ** 2 / (p * np.abs(nz) ** 2))))


def second_order_rate(adjacency: np.ndarray, gamma: float) -> float:
    """Return the decay rate (1/s) of second-order consensus with relative damping.

    The decay rate of the disagreement of x'' = -L x - gamma L x': the smallest
    -Re(lambda) over the modes of the nonzero eigenvalues (<= 0: no consensus).

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.
    gamma : float
        Relative damping gain, s.

    Returns
    -------
    float
        The decay rate, 1/s: 0 without a spanning tree, inf for a single vehicle, <= 0
        when the modes do not decay (gamma <= gamma_bar).
    """
    agents = tuple(str(i) for i in range(len(adjacency)))
    if not has_spanning_tree(adjacency, agents):
        return 0.0
    nz = nonzero(eig_laplacian(adjacency))
    if not len(nz):
        return math.inf
    return float(-second_order_eigenvalues(-nz, gamma).real.max())


def absolute_damping_rate(adjacency: np.ndarray, alpha: float) -> float:
    """Return the decay rate (1/s) of second-order consensus with absolute damping.

    The decay rate of the disagreement of x'' = -alpha x' - L x (absolute damping):
    modes lambda^2 + alpha lambda + a = 0 for each nonzero eigenvalue a of L.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.
    alpha : float
        Absolute damping gain, 1/s.

    Returns
    -------
    float
        The decay rate, 1/s: 0 without a spanning tree, inf for a single vehicle.
    """
    agents = tuple(str(i) for i in range(len(adjacency)))
    if not has_spanning_tree(adjacency, agents):
        return 0.0
    nz = nonzero(eig_laplacian(adjacency))
    if not len(nz):
        return math.inf
    root = np.sqrt(alpha ** 2 - 4 * nz.astype(complex))
    lam = np.concatenate([(-alpha + root) / 2, (-alpha - root) / 2])
    return float(-lam.real.max())


def delay_bound(adjacency: np.ndarray, k: float = 1.0) -> float:
    """Return the largest communication delay (s) consensus tolerates.

    pi / (2 k lambda_max(L)) (s): x' = -k L x(t - tau) on the undirected graph
    ``adjacency`` reaches consensus iff tau is below it (Olfati-Saber and Murray 2004,
    Theorem 10: the characteristic roots s = -k mu e^{-s tau} of each eigenvalue mu of
    L stay in the left half-plane iff k mu tau < pi / 2). inf without edges.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        A symmetric (undirected) adjacency matrix.
    k : float
        Consensus gain, 1/s (default 1).

    Returns
    -------
    float
        The delay bound, s; inf for a graph without edges.
    """
    lam = float(np.linalg.eigvalsh(laplacians(adjacency))[-1])
    return math.inf if lam <= ZERO else math.pi / (2 * k * lam)


def leaders_reach_all(adjacency: np.ndarray, leaders: np.ndarray) -> bool:
    """Return whether every vehicle is reached, through the graph, from some leader.

    Whether every vehicle is reached, through the graph, from some leader (then
    L + diag(leaders) is nonsingular and the estimates track the reference).

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.
    leaders : numpy.ndarray, shape (n,)
        1 for a vehicle that hears the reference, else 0.

    Returns
    -------
    bool
        True when every vehicle has a path from a leader.
    """
    n = len(adjacency)
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = adjacency
    a[:n, n] = np.asarray(leaders, float)        # the leaders hear the reference
    agents = tuple(str(i) for i in range(n + 1))
    return str(n) in spanning_tree_roots(a, agents)


def union_spanning_tree(adjacency: np.ndarray, window: int) -> bool:
    """Return whether every window of a schedule has a directed spanning tree.

    Whether the union of the graphs over every ``window`` consecutive steps of a
    realised schedule (K, n, n) has a directed spanning tree.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (K, n, n)
        A realised schedule: the adjacency matrix at every step.
    window : int
        Window length, steps (clipped to [1, K]).

    Returns
    -------
    bool
        True when the union over every window has a directed spanning tree.
    """
    k, n = adjacency.shape[0], adjacency.shape[1]
    w = max(1, min(window, k))
    csum = np.concatenate([np.zeros((1, n, n)), np.cumsum(adjacency, axis=0)])
    agents = tuple(str(i) for i in range(n))
    seen: dict[bytes, bool] = {}
    for u in (csum[w:] - csum[:-w]) > 0:
        key = u.tobytes()
        if key not in seen:
            seen[key] = has_spanning_tree(u, agents)
        if not seen[key]:
            return False
    return True


def union_leaders_reach_all(adjacency: np.ndarray, leaders: np.ndarray, window: int) -> bool:
    """``leaders_reach_all`` for the union over every ``window`` consecutive steps.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (K, n, n)
        A realised schedule: the adjacency matrix at every step.
    window : int
        Window length, steps (clipped to [1, K]).
    leaders : numpy.ndarray, shape (n,)
        1 for a vehicle that hears the reference, else 0.

    Returns
    -------
    bool
        True when, in the union over every window, every vehicle is reached from a
        leader.
    """
    k, n = adjacency.shape[0], adjacency.shape[1]
    w = max(1, min(window, k))
    csum = np.concatenate([np.zeros((1, n, n)), np.cumsum(adjacency, axis=0)])
    seen: dict[bytes, bool] = {}
    for u in (csum[w:] - csum[:-w]) > 0:
        key = u.tobytes()
        if key not in seen:
            seen[key] = leaders_reach_all(u.astype(float), leaders)
        if not seen[key]:
            return False
    return True


def tracking_rate(adjacency: np.ndarray, alpha: float, k: float, order: int = 1,
                  damping: float = 2.0, leaderless: bool = False) -> float:
    """Return the decay rate (1/s) of the formation-tracking errors.

    Decay rate (1/s) of the formation-tracking errors e = r - r^d of
    ``stlplan.control.formation`` with exact frame estimates: e' = -(alpha I + k L) e
    (``order`` 1) or e'' = -c e' - c (alpha I + k L) e (``order`` 2, c = ``damping``),
    modes lambda^2 + c lambda + c a = 0 for each eigenvalue a of alpha I + k L.
    ``leaderless``: alpha = 0 and the zero eigenvalue (the common drift the team
    agrees on) is left out, so this is the rate of the disagreement.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (n, n)
        ``adjacency[i, j] = 1`` when vehicle i receives vehicle j.
    alpha : float
        Gain pulling each vehicle to its own slot, 1/s (ignored when ``leaderless``).
    k : float
        Consensus gain, 1/s.
    order : int
        1 (velocity-controlled vehicles) or 2 (acceleration-controlled).
    damping : float
        c, 1/s, for ``order`` 2 (default 2).
    leaderless : bool
        Rate of the disagreement only (the common drift left out).

    Returns
    -------
    float
        The decay rate, 1/s: 0 leaderless without a spanning tree, inf leaderless for a
        single vehicle, <= 0 when the errors do not decay.
    """
    mu = eig_laplacian(adjacency)
    if leaderless:
        if not has_spanning_tree(adjacency, tuple(str(i) for i in range(len(adjacency)))):
            return 0.0
        mu = nonzero(mu)
        if not len(mu):
            return math.inf
    a = (0.0 if leaderless else alpha) + k * mu.astype(complex)
    if order == 1:
        return float(a.real.min())
    root = np.sqrt(damping ** 2 - 4 * damping * a)
    lam = np.concatenate([(-damping + root) / 2, (-damping - root) / 2])
    return float(-lam.real.max())


def _sampled_instability(adjacency: np.ndarray, alpha: float, k: float, gamma: float,
                         leaderless: bool, delay: float, step: float, order: int = 1,
                         damping: float = 2.0) -> str:
    """Return why the law sampled every ``step`` s diverges ('' if it does not).

    First order, the run updates e[k+1] = e[k] - h (alpha I + k L) e[k] (the frame
    estimates xi[k+1] = xi[k] - h gamma (xi[k] - xi_r[k]) with leaders) on every graph of
    the schedule: stable iff |1 - h a| < 1 for each eigenvalue a of alpha I + k L
    (leaderless, the zero eigenvalue left out). Second order, the acceleration
    c (-a e - v) is held over h and integrated exactly: [e, v] is multiplied by
    [[1 - h^2 c a / 2, h - h^2 c / 2], [-h c a, 1 - h c]], stable iff its spectral
    radius is below 1. With a delay of lag = round(D / h) updates (the leaderless
    undirected first-order case ``guarantee`` covers), e[k+1] = e[k] - h k L e[k - lag],
    stable iff h k mu < 2 sin(pi / (4 lag + 2)) for each nonzero mu (Levin and May 1976).
    """
    lag = round(delay / step) if delay > 0 else 0
    worst = 0.0
    for adj in {a.tobytes(): a for a in adjacency}.values():
        mu = eig_laplacian(adj)
        if leaderless:
            mu = nonzero(mu)
        if len(mu):
            a = (0.0 if leaderless else alpha) + k * mu.astype(complex)
            if lag:
                worst = max(worst, float(np.abs(mu).max()))
            elif order == 2:
                c, h = damping, step
                for am in a:
                    m = np.array([[1 - h * h * c * am / 2, h - h * h * c / 2],
                                  [-h * c * am, 1 - h * c]])
                    worst = max(worst, float(np.abs(np.linalg.eigvals(m)).max()))
            else:
                worst = max(worst, float(np.abs(1 - step * a).max()))
    rate = f"sampled every {step:g} s (the control rate {1 / step:.4g} Hz)"
    if lag:
        limit = 2 * math.sin(math.pi / (4 * lag + 2))
        if step * k * worst >= limit:
            return (f"{rate} with the delay as {lag} updates, h k lambda_max = "
                    f"{step * k * worst:.4g} is not below 2 sin(pi / (4 lag + 2)) = "
                    f"{limit:.4g}: the sampled delayed consensus x[k+1] = x[k] - h k L "
                    "x[k - lag] diverges (Levin and May 1976) although the delay is below "
                    "the continuous bound; raise --rate")
        return ""
    if worst >= 1:
        what = ("the spectral radius of the held-acceleration step" if order == 2
                else "max |1 - h (alpha + k mu)|")
        return (f"{rate}, the law is unstable: {what} = {worst:.4g} >= 1 over the "
                "Laplacian eigenvalues mu, so the continuous-time rates do not carry "
                "over; raise --rate or lower alpha, k" + (", damping" if order == 2 else ""))
    if not leaderless and abs(1 - step * gamma) >= 1:
        return (f"{rate}, the frame estimates are unstable: |1 - h gamma| = "
                f"{abs(1 - step * gamma):.4g} >= 1; raise --rate or lower gamma")
    return ""


@dataclass(frozen=True)
class ConsensusReport:
    """What the (realised) graph guarantees for a formation.

    The Laplacian spectrum of
    the graph (switching: of the mean graph over the first window), the rates (1/s),
    gamma_bar, whether the leaders reach everyone
    in the union over every window of ``window_s`` seconds, and the verdict.
    """

    eigenvalues: tuple[complex, ...]
    spanning_tree: bool
    leaders_reach: bool
    window_s: float
    estimation_rate: float
    tracking_rate: float
    relative_rate: float
    critical_gamma: float
    predicted_rate: float
    guaranteed: bool
    reason: str
    delay: float = 0.0
    delay_bound: float | None = None      #: pi / (2 k lambda_max) where it applies

    def to_dict(self) -> dict:
        """Return the report as a strict-JSON fragment (non-finite numbers as None).

        Returns
        -------
        dict
            The eigenvalues as [re, im] pairs, the flags, rates (1/s), gamma_bar, delay and
            delay bound (s), the verdict and its reason.
        """
        def num(v: float):
            return None if not math.isfinite(v) else float(v)
        return {"laplacian_eigenvalues": [[float(m.real), float(m.imag)]
                                          for m in self.eigenvalues],
                "spanning_tree_in_union": self.spanning_tree,
                "leaders_reach_all_in_union": self.leaders_reach,
                "window_s": self.window_s,
                "estimation_rate": num(self.estimation_rate),
                "tracking_rate": num(self.tracking_rate),
                "relative_rate": num(self.relative_rate),
                "critical_gamma": num(self.critical_gamma),
                "predicted_rate": num(self.predicted_rate),
                "delay_s": self.delay,
                "delay_bound_s": None if self.delay_bound is None else num(self.delay_bound),
                "guaranteed": self.guaranteed, "reason": self.reason}


def guarantee(adjacency: np.ndarray, leaders: np.ndarray, dt: float, window_s: float,
              alpha: float, k: float, gamma: float, order: int = 1, damping: float = 2.0,
              leaderless: bool = False, delay: float = 0.0, step: float = 0.0
              ) -> ConsensusReport:
    """Check what a realised schedule guarantees for a formation.

    The theory check of a formation over a realised schedule ``adjacency`` (K, n, n)
    at steps of ``dt`` s. With leaders, every vehicle must be reached from a leader in
    the union of the graphs over every window of ``window_s`` s (else some estimate of
    the frame never converges); the formation error then decays at
    min(gamma, ``tracking_rate``). Leaderless, the union over every window must have a
    directed spanning tree, and the disagreement decays at ``tracking_rate``. On a
    switching schedule the rates are those of the mean graph over the first window
    (an estimate) and only the convergence itself is claimed. With a communication
    ``delay`` (s), leaderless first-order consensus on a fixed undirected graph is
    guaranteed iff the delay is below ``delay_bound``; every other case with a delay is
    not guaranteed (no bound is known here). Given the control ``step`` h of a
    first-order run, the sampled law must be stable too (``_sampled_instability``):
    Euler's condition max |1 - h (alpha + k mu)| < 1 over every graph's Laplacian
    eigenvalues mu (and h gamma < 2 for the estimates), and with a delay of lag = D / h
    updates, h k lambda_max < 2 sin(pi / (4 lag + 2)), the sampled delayed consensus
    x[k+1] = x[k] - h k L x[k - lag] (Levin and May 1976): below the continuous bound
    the sampled run can still diverge.

    Parameters
    ----------
    adjacency : numpy.ndarray, shape (K, n, n)
        The realised schedule, one adjacency matrix per step.
    leaders : numpy.ndarray, shape (n,)
        1 for a vehicle that knows the frame, else 0 (ignored when ``leaderless``).
    dt : float
        Schedule step, s.
    window_s : float
        Length of the window the unions are taken over, s.
    alpha : float
        Gain pulling each vehicle to its slot, 1/s.
    k : float
        Consensus gain between vehicles, 1/s.
    gamma : float
        Gain of the frame estimation, 1/s (its error decays at this rate).
    order : int
        1 (velocity-controlled) or 2 (acceleration-controlled) vehicles.
    damping : float
        c, 1/s, for ``order`` 2.
    leaderless : bool
        The team agrees on a frame without leaders.
    delay : float
        Uniform communication delay, s (default 0: none).
    step : float
        The control step h of the simulated run, s (default 0: continuous time, no
        sampled-stability check).

    Returns
    -------
    ConsensusReport
        The spectrum, rates, verdict (``guaranteed``) and its reason.
    """
    steps = max(1, round(window_s / dt))
    tree = union_spanning_tree(adjacency, steps)
    reach = tree if leaderless else union_leaders_reach_all(adjacency, leaders, steps)
    switching = bool(np.any(adjacency != adjacency[0]))
    # switching: the rates of the mean graph over the first window (averaging, exact in
    # the limit of fast switching); otherwise of the one graph
    adj0 = adjacency[:steps].mean(axis=0) if switching else adjacency[0]
    track = tracking_rate(adj0, alpha, k, order, damping, leaderless)
    est = math.inf if leaderless else (gamma if reach else 0.0)
    rho = first_order_rate(adj0)
    predicted = min(est, track) if reach else 0.0
    if reach and predicted <= 0:
        reach, why = False, (f"the tracking gains give no decay (rate {track:.3g}/s): "
                             "raise alpha or k")
    elif reach:
        who = ("the union of the graphs over every {w:g} s window has a directed spanning "
               "tree" if leaderless else "every vehicle hears a leader through the union of "
               "the graphs over every {w:g} s window").format(w=window_s)
        why = (f"{who}: " + ("" if leaderless else f"frame estimates converge at rate "
                             f"{gamma:g}/s, ") + f"formation errors decay at rate "
               f"{predicted:.4g}/s")
        if switching:
            why += (f" (switching topology: the rate is that of the mean graph over the "
                    f"first {window_s:g} s, an estimate; only the convergence is guaranteed)")
    elif leaderless:
        why = (f"the union of the graphs over some {window_s:g} s window has no directed "
               "spanning tree: the vehicles cannot agree on a common frame")
    else:
        why = (f"some vehicle is not reached from any leader in the union of the graphs "
               f"over some {window_s:g} s window: its estimate of the frame cannot converge, "
               "so the formation is not guaranteed")
    bound: float | None = None
    if delay > 0:
        covered = (leaderless and order == 1 and not switching
                   and np.array_equal(adj0, adj0.T))
        limit = delay_bound(adj0, k) if covered else math.inf
        bound = limit if covered else None
        if not covered:
            reach, why = False, (f"a communication delay of {delay:g} s: no delay bound is "
                                 "known for this case (Olfati-Saber and Murray's covers "
                                 "leaderless first-order consensus on a fixed undirected "
                                 "graph), so the delay-free guarantee does not carry over")
        elif delay >= limit:
            reach, why = False, (f"the delay {delay:g} s is not below pi / (2 k lambda_max) "
                                 f"= {limit:.4g} s (Olfati-Saber and Murray 2004): the "
                                 "consensus diverges")
        elif reach:
            why += (f"; the delay {delay:g} s is below pi / (2 k lambda_max) = {limit:.4g} s "
                    "(Olfati-Saber and Murray 2004), the rate above ignores it")
    if reach and step > 0:
        unstable = _sampled_instability(adjacency, alpha, k, gamma, leaderless, delay, step,
                                        order, damping)
        if unstable:
            reach, why = False, unstable
    return ConsensusReport(tuple(complex(m) for m in eig_laplacian(adj0)), tree, reach,
                           window_s, est, track, alpha + k * rho, critical_gamma(adj0),
                           predicted if reach else 0.0, reach, why, delay, bound)
