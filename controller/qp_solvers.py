"""QP backends for the standing controller: OSQP with a kept workspace, or any qpsolvers solver.

Every backend solves  min 1/2 x'Hx + g'x  s.t.  l <= A x <= u  with a sparsity pattern fixed at
construction (dense blocks here). The OSQP backend sets its workspace up once and only updates
values each tick, warm-started from the previous solution; qpsolvers' one-shot ``solve_problem``
rebuilds everything each call (kept for comparison and for solvers OSQP is not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from robots.errors import InvalidConfigError


@dataclass(frozen=True)
class QPResult:
    x: np.ndarray | None  # None when the solver failed
    status: str
    iterations: int


class QPBackend(Protocol):
    """A solver of the standing QP's problems. One that keeps state between solves (OSQP's warm
    start) has ``cold_start()`` too: :meth:`controller.standing_qp.StandingQP.reset` calls it,
    so that an episode does not depend on the one before."""

    name: str

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult: ...


def _csc_order(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of ``mask``'s entries in CSC order (column-major, rows ascending)."""
    rows, cols = np.nonzero(mask)
    order = np.lexsort((rows, cols))
    return rows[order], cols[order]


class OsqpBackend:
    """OSQP, workspace kept across ticks and warm-started.

    ``h_pattern`` and ``a_pattern`` are the structural non-zeros of H and A (dense when omitted):
    every tick only their values are handed to OSQP, so the KKT factorisation works on the real
    sparsity of the whole-body dynamics (a leg's joints never couple with the other leg's).
    ``scaling`` is OSQP's number of Ruiz equilibration passes; they re-run on every matrix update,
    and on the standing QP they cost more than they save (measured: tick p50 681 -> 481 us).

    A solve that ends on a non-finite iterate (a non-finite input, one glitched state: every later
    solve warm-started from it failed, 0 of 200) starts the next one cold, as
    :meth:`cold_start` does, which a controller's reset calls; a solve that fails with a finite
    iterate (its iteration limit) warm-starts the next as a success does.
    """

    name = "osqp"

    def __init__(
        self,
        n: int,
        m: int,
        h_pattern: np.ndarray | None = None,
        a_pattern: np.ndarray | None = None,
        eps: float = 1e-4,
        max_iter: int = 400,
        scaling: int = 0,
    ) -> None:
        import osqp

        self.n, self.m = n, m
        h_mask = np.ones((n, n), dtype=bool) if h_pattern is None else np.asarray(h_pattern, dtype=bool)
        a_mask = np.ones((m, n), dtype=bool) if a_pattern is None else np.asarray(a_pattern, dtype=bool)
        h_mask = np.triu(h_mask | h_mask.T | np.eye(n, dtype=bool))
        self._p_rows, self._p_cols = _csc_order(h_mask)
        self._a_rows, self._a_cols = _csc_order(a_mask)
        # Set up with ones on the pattern so that no structural entry is dropped as a zero.
        p_pattern = sp.csc_matrix((np.ones(len(self._p_rows)), (self._p_rows, self._p_cols)), shape=(n, n))
        a_pattern_csc = sp.csc_matrix((np.ones(len(self._a_rows)), (self._a_rows, self._a_cols)), shape=(m, n))
        self._px: np.ndarray | None = None
        self._cold = False
        self._rho = 0.1  # OSQP's default, set explicitly to be restored by cold_start
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=p_pattern,
            q=np.zeros(n),
            A=a_pattern_csc,
            l=-np.ones(m),
            u=np.ones(m),
            rho=self._rho,
            eps_abs=eps,
            eps_rel=eps,
            max_iter=max_iter,
            warm_starting=True,
            polishing=False,
            verbose=False,
            adaptive_rho=True,
            check_termination=10,
            scaling=scaling,
        )

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult:
        invalid = problem_fault(H, g, A, l, u)
        if invalid is None and past_solver_infinity(l, u):
            invalid = f"a bound past the solver's infinity ({SOLVER_INFINITY:g})"
        if invalid is not None:  # OSQP's update() only prints its own check, then solves the last data
            return QPResult(None, invalid, 0)
        px = H[self._p_rows, self._p_cols]
        if self._px is not None and np.array_equal(px, self._px):
            # The standing QP's Hessian is constant: not re-sent (OSQP then refactors for A only).
            self._solver.update(q=g, Ax=A[self._a_rows, self._a_cols], l=l, u=u)
        else:
            self._px = px
            self._solver.update(Px=px, q=g, Ax=A[self._a_rows, self._a_cols], l=l, u=u)
        if self._cold:  # after this tick's matrices: OSQP's z = A x of the last tick's A (NaN) would stay
            self._cold = False
            self._solver.update_settings(rho=self._rho)
            self._solver.warm_start(x=np.zeros(self.n), y=np.zeros(self.m))
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        finite = result.x is not None and bool(np.isfinite(result.x).all())
        if not finite:  # a NaN iterate would seed every later solve
            self.cold_start()
        # "solved inaccurate" is OSQP's optimality test met at ten times eps at the iteration
        # limit (its documented status values): 1e-3 absolute plus 1e-3 of the rows' size (half a
        # newton on a 500 N contact force), well inside a torque command's own error.
        solved = status in ("solved", "solved inaccurate") and finite
        return QPResult(np.array(result.x) if solved else None, status, int(result.info.iter))

    def cold_start(self) -> None:
        """Start the next solve as the first one after setup: zero primal and dual iterates, not
        the last solution, and the initial step size rho, not the one adapted since (set once the
        next solve's matrices are in: a NaN left in A by a glitched state would otherwise make the
        restarted iterate NaN again)."""
        self._cold = True


# OSQP's infinity: a finite bound at or past it fails OSQP's data check (a lower bound of 4e31,
# an equality at -4e31), which its update() only prints before it solves the last tick's data.
SOLVER_INFINITY = 1e30


def problem_fault(H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> str | None:
    """Why a QP cannot be solved as given, or None: a NaN or infinity in H, g or A (a sum is
    finite only if every term is), a NaN bound or a row whose lower bound is over its upper one
    (infinite bounds are no bounds). Every backend refuses it before solving: OSQP solved the
    last tick's data instead, DAQP dropped a NaN row and said solved."""
    if not math.isfinite(float(H.sum()) + float(g.sum()) + float(A.sum())):
        return "non-finite problem data"
    if not bool((l <= u).all()):  # false for a NaN on either side too
        return "NaN or crossed bounds"
    return None


def past_solver_infinity(l: np.ndarray, u: np.ndarray) -> bool:
    """Whether a finite bound is at or past :data:`SOLVER_INFINITY` (a state of 1e16 rad/s puts
    the dynamics rows' there). OSQP's update() refuses such data, only printing so, and solves the
    last tick's problem, reported solved; DAQP and qpsolvers fail these by themselves."""
    size = np.abs(np.concatenate((l, u)))  # one pass: the infinities are no bounds
    return bool(np.count_nonzero(size >= SOLVER_INFINITY) != np.count_nonzero(size == math.inf))


class DaqpBackend:
    """DAQP (dual active-set, dense), solved cold each tick.

    The standing QP is small and dense enough (56 variables, 78 rows on Talos) that a dense
    active-set solve beats OSQP's sparse factorisation: measured on the same recorded problems,
    p50 48 against 111 us (``benchmarks/controller_tick.py``). An active-set solution is exact
    on its active set, where OSQP's stops at its tolerance. Warm-starting from the previous
    tick's multipliers cuts the iterations to one but not the time (the dense factorisation
    dominates; measured p50 55 against 48 us cold), so every tick starts cold: no state.

    ``reduce_equalities``: DAQP's equality reduction (its default, ``eq_reduction`` automatic)
    eliminates the equality rows in its setup; off (here the default) they enter the active
    set as constraints that never leave it. On the standing QP's 24 equality rows the reduction
    costs more than it saves: the setup is most of a solve (1 to 3 active-set iterations), and
    on the same recorded problems DAQP reports 26 against 64 us of setup, the whole call p50 47
    against 79 us, the same solutions to 6e-13 (``benchmarks/controller_tick.py`` prints both).
    """

    name = "daqp"
    _EQUALITY, _UNBOUNDED = 5, 1e30

    def __init__(self, equality_rows: np.ndarray, iter_limit: int = 1000, reduce_equalities: bool = False) -> None:
        try:
            import daqp
        except ImportError as exc:  # pragma: no cover - daqp is a dependency
            raise InvalidConfigError("QP solver 'daqp' is not installed (pip install daqp)", "solver") from exc
        self._daqp = daqp
        self._sense = np.where(np.asarray(equality_rows, dtype=bool), self._EQUALITY, 0).astype(np.intc)
        self._iter_limit = iter_limit
        self._eq_reduction = 0 if reduce_equalities else -1  # DAQP's: 0 automatic, -1 off

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult:
        invalid = problem_fault(H, g, A, l, u)
        if invalid is not None:  # DAQP drops a NaN row and reports the rest solved
            return QPResult(None, invalid, 0)
        big = self._UNBOUNDED
        upper = np.minimum(u, big)
        lower = np.maximum(l, -big)
        try:
            x, _, flag, info = self._daqp.solve(
                np.ascontiguousarray(H),
                np.ascontiguousarray(g),
                np.ascontiguousarray(A),
                upper,
                lower,
                self._sense.copy(),  # DAQP writes the active set into it
                iter_limit=self._iter_limit,
                eq_reduction=self._eq_reduction,
            )
        except Exception as exc:  # a backend's own error is a failed solve, never a crash
            return QPResult(None, f"error: {exc}", 0)
        iterations = int(info.get("iterations", 0))
        if flag != 1:
            return QPResult(None, f"daqp exit flag {flag}", iterations)
        if not np.isfinite(x).all():  # flag 1 is DAQP's "solved": a non-finite input gave it NaN
            return QPResult(None, "non-finite solution", iterations)
        return QPResult(np.array(x), "solved", iterations)


class QpsolversBackend:
    """Any solver qpsolvers knows (``daqp``, ``proxqp``, ``quadprog``, ``osqp`` one-shot, ...)."""

    def __init__(self, solver: str, equality_rows: np.ndarray) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise InvalidConfigError(
                f"QP solver {solver!r} is not installed; available: {', '.join(qpsolvers.available_solvers)}",
                "solver",
            )
        self.name = solver
        self._eq = np.asarray(equality_rows, dtype=bool)

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult:
        import qpsolvers

        invalid = problem_fault(H, g, A, l, u)
        if invalid is not None:  # a NaN bound read as no bound
            return QPResult(None, invalid, 0)
        ineq = ~self._eq
        a_in, l_in, u_in = A[ineq], l[ineq], u[ineq]
        upper, lower = np.isfinite(u_in), np.isfinite(l_in)
        G = np.vstack([a_in[upper], -a_in[lower]])
        h = np.concatenate([u_in[upper], -l_in[lower]])
        problem = qpsolvers.Problem(H, g, G, h, A[self._eq], l[self._eq])
        try:
            solution = qpsolvers.solve_problem(problem, solver=self.name)
        except Exception as exc:  # a backend's own error is a failed solve, never a crash
            return QPResult(None, f"error: {exc}", 0)
        x = solution.x
        ok = bool(solution.found) and x is not None and np.isfinite(x).all()
        if ok and x is not None and (violation := bound_violation(A, l, u, x)) > 0:
            # qpsolvers' DAQP (its equality reduction) called x0 = 1 and x0 = 2 found, off one by 1.
            return QPResult(None, f"solution off its rows by {violation:.3g}", 0)
        return QPResult(np.array(x) if ok else None, "solved" if ok else "failed", 0)


# How far a qpsolvers backend's solution may sit outside its rows, as a share of the problem's
# size (1 + the largest of |A x| and the finite bounds, OSQP's own measure): its OSQP's tolerance
# left rows bounded at 0 up to 0.02 off during a push, on rows of hundreds of newtons.
ROW_TOLERANCE = 1e-2


def bound_violation(A: np.ndarray, l: np.ndarray, u: np.ndarray, x: np.ndarray) -> float:
    """How far ``A x`` lies outside ``[l, u]`` past :data:`ROW_TOLERANCE` of the problem's size,
    the worst row's excess (0 inside)."""
    ax = A @ x
    bounds = np.concatenate((l, u))
    size = max(float(np.abs(ax).max(initial=0.0)), float(np.abs(bounds[np.isfinite(bounds)]).max(initial=0.0)))
    worst = float(np.maximum(l - ax, ax - u).max(initial=0.0))  # -inf on rows bounded on one side
    return max(worst - ROW_TOLERANCE * (1.0 + size), 0.0)


def make_backend(
    solver: str,
    n: int,
    m: int,
    equality_rows: np.ndarray,
    h_pattern: np.ndarray | None = None,
    a_pattern: np.ndarray | None = None,
) -> QPBackend:
    """``osqp`` (kept workspace, warm-started), ``daqp`` (dense active set, cold) or the name of any
    qpsolvers backend (``qpsolvers:osqp`` for qpsolvers' one-shot OSQP)."""
    if solver == "osqp":
        return OsqpBackend(n, m, h_pattern, a_pattern)
    if solver == "daqp":
        return DaqpBackend(equality_rows)
    return QpsolversBackend(solver.removeprefix("qpsolvers:"), equality_rows)
