"""``mu0`` for 2-6 contacts in 3-D with circular friction cones, through CasADi's ``daqp``.

What casadi 3.8 offers, and the choice. The wheel's ``conic`` plugins that load are
daqp, highs, osqp, qpoases, qrqp, superscs, fatrop, hpipm, proxqp, ipqp, clp, cbc (no
clarabel, no licensed mosek/gurobi/cplex). None of the reliable ones takes a second-order
cone: superscs rejects SOC blocks, and qpoases/qrqp/osqp gave wrong feasibility verdicts
(MATH.md 2). ``daqp`` (a dual active-set QP solver) is exact on linear constraints and
fast, so the circular cones are handled *outside* the solver by polyhedral outer
approximation refined with cutting planes:

* Each contact carries ``STATIC_CUTS`` fixed tangent directions plus ``ADAPTIVE_CUTS``
  slots; a cut ``d . f_i <= tan(theta) n_i . f_i`` (``d`` a unit tangent) is implied by the
  true cone ``||f_i - a_i n_i|| <= tan(theta) a_i``, so the polyhedron contains the cone.
* At a trial ``theta`` the QP ``min ||f||^2`` (H = I: strictly convex, so daqp's verdicts
  are clean) over ``G f = 0``, the normalisation, the load rows and the cuts is solved.
  *Infeasible* means infeasible for the true cones too (outer approximation): a lower
  bound. A returned point is checked against every linear constraint (tolerance 1e-9
  scaled by |f|: at 1e-7 points breaking a load row by 5e-7 passed, and their angle undercut
  the true mu0 by 1e-6 rad; the HiGHS referee runs at 1e-10 for the same reason); if it passes, the cone angle it actually needs is an achievable value,
  hence an upper bound, whatever the solver's flag said. Where the point leaves a true
  cone, the slot of that contact is refilled with the tangent direction of its force
  (the deepest cut at that point).
* The bracket ``[lower, upper]`` on ``theta = atan(mu)`` shrinks until narrower than
  ``THETA_TOLERANCE``; the result is the upper end. That is an angle a verified point
  achieves (within ``CONE_TOLERANCE``), except after a *tolerance accept*: when bisection
  lands on the same ``theta`` ``MAX_REPEATS`` times (the cuts refined each time, daqp's
  polyhedron still feasible, its verified point still needing more than ``theta +
  CONE_TOLERANCE``), ``upper`` is set to that ``theta`` with no point checked to achieve
  it, accepting the solvers' tolerance; ``solver.tolerance_accepts`` counts these.
  Values above ``MU0_CAP`` (and ``theta = pi/2``) are reported as ``inf``, as in :mod:`.mu0`.

The solver is built once per contact count and reused: every call only passes new
numbers (points, normals, ``theta``, cut directions) into the same sparsity pattern.
For ``beta = 0`` this solver computes the *closed* infimum (rows ``a_i >= 0``: a contact
may end up unloaded, and then needs no friction), as the least of the bracketed value and
the closed infima of the grasps without one contact (where the infimum unloads a contact). The strict infimum (``a_i > 0``) can be
larger where an unloaded contact's cone cannot take any internal force, e.g. a normal far
out of the plane of three contacts; the exact three-contact path in :mod:`.mu0` handles
that case, and for planar grasps the two agree; so they do for three collinear contacts
(which :mod:`.mu0` sends here), where the other two can balance any small force added at
an unloaded contact. (Normalising ``a_i = 1`` per contact makes it exact in principle, but
the minimum-norm point then diverges as ``mu`` approaches the infimum and daqp misjudges
feasibility.)
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from controlbasis.errors import GraspError

from .mu0 import DEFAULT_BETA, MU0_CAP, THETA_TOLERANCE, _mu0_two_scalar, check_beta
from .wrench import validate_contacts

STATIC_CUTS = 8
ADAPTIVE_CUTS = 8
MAX_SOLVES = 400
"""QP solves per bracketing; exceeding it raises GraspError (never observed on the test grasps)."""
MAX_REPEATS = 4
"""Bisection steps in a row at the same theta (cuts refined after each) before that theta
is accepted as the upper end without a verified point there (``tolerance_accepts``)."""
VERIFY_TOLERANCE = 1e-9
"""Linear rows of a returned point must hold to this, scaled by max(1, |f|)."""
CONE_TOLERANCE = 1e-10
"""Radians: a point whose forces need at most theta + this passes the cone check at theta
(and daqp's point passes the cut rows within 1e3 times this, per unit force)."""
UNLOADED = 1e-7
"""A contact whose force is below this fraction of the largest counts as unloaded (beta = 0:
it needs no friction; daqp cannot resolve the direction of a force of that size)."""

# Measured: with daqp's defaults (and even primal_tol = 1e-10 alone) it reported success for
# points violating a cut by 1.4e-6; zero_tol = 1e-15 made the same verdict come out right.
_DAQP_OPTIONS = {"primal_tol": 1e-12, "zero_tol": 1e-15}
_HIGHS_OPTIONS = {"output_flag": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


class CasadiMu0Solver:
    """``mu0`` of ``k`` contacts (2 <= k <= 6) for a fixed load floor ``beta``.

    Build once, call :meth:`mu0` many times. ``solves`` counts QP calls (for benchmarks).
    """

    def __init__(self, k: int, beta: float = DEFAULT_BETA) -> None:
        if not 2 <= int(k) <= 6:
            raise GraspError(f"CasadiMu0Solver supports 2 to 6 contacts, got {k}")
        self.k = int(k)
        self.beta = check_beta(beta)
        self.cuts = STATIC_CUTS + ADAPTIVE_CUTS
        pairs = [(i, j) for i in range(self.k) for j in range(self.k) if i != j]
        self._pairs = np.array(pairs)
        self._row_norm = 0
        self._rows_load = slice(1, 1 + len(pairs))
        self._rows_cut = slice(1 + len(pairs), 1 + len(pairs) + self.k * self.cuts)
        self.n_rows = self._rows_cut.stop
        self.n_vars = 3 * self.k
        self._qps: dict[int, ca.Function] = {}
        self._lps: dict[int, ca.Function] = {}
        self.highs_checks = 0
        self.solves = 0
        self.rejected = 0
        self.tolerance_accepts = 0
        # Lower bounds of the load rows: a_i - beta a_j >= 0; for beta = 0 keep one row per i.
        self._lba_load = np.zeros(len(pairs))
        if self.beta == 0.0:
            self._lba_load[self._pairs[:, 1] != (self._pairs[:, 0] + 1) % self.k] = -np.inf
        angles = 2 * np.pi * np.arange(STATIC_CUTS) / STATIC_CUTS
        self._static = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        odd = 2 * np.pi * (np.arange(ADAPTIVE_CUTS) + 0.5) / ADAPTIVE_CUTS
        self._adaptive0 = np.stack([np.cos(odd), np.sin(odd)], axis=1)

    def qp(self, dim: int) -> ca.Function:
        """The daqp solver over ``dim`` null-space coordinates (built on first use, then reused)."""
        if dim not in self._qps:
            structure = {"h": ca.Sparsity.diag(dim), "a": ca.Sparsity.dense(self.n_rows, dim)}
            options = {"daqp": _DAQP_OPTIONS, "error_on_fail": False, "print_time": False}
            self._qps[dim] = ca.conic(f"mu0_daqp_{self.k}_{dim}", "daqp", structure, options)
        return self._qps[dim]

    def lp(self, dim: int) -> ca.Function:
        """HiGHS on the same rows (a feasibility LP), the referee where daqp's point fails."""
        if dim not in self._lps:
            structure = {"h": ca.Sparsity(dim, dim), "a": ca.Sparsity.dense(self.n_rows, dim)}
            options = {"error_on_fail": False, "print_time": False, "highs": _HIGHS_OPTIONS}
            self._lps[dim] = ca.conic(f"mu0_highs_{self.k}_{dim}", "highs", structure, options)
        return self._lps[dim]

    # --- public -------------------------------------------------------------------------

    def mu0(self, points: np.ndarray, normals: np.ndarray) -> float:
        """``mu0`` of one grasp, ``(k, 3)`` points (m) and inward normals; ``inf`` if none."""
        p, n = validate_contacts(points, normals, min_contacts=2)
        if p.shape[0] != self.k:
            raise GraspError(f"this solver was built for {self.k} contacts, got {p.shape[0]}")
        value = float(np.tan(min(_Grasp(self, p, n).bracket(np.ones(self.k)), np.pi / 2)))
        if self.beta == 0.0:
            value = min(value, self._best_without_one(p, n))
        return value if value <= MU0_CAP else float("inf")

    def _best_without_one(self, p: np.ndarray, n: np.ndarray) -> float:
        """The least closed infimum over the grasps of ``k - 1`` of these contacts (beta = 0).

        Where the closed infimum is reached with a contact unloaded (``a_i = 0``, so
        ``f_i = 0``), the others hold a grasp of their own; near that point the least-norm
        QP point has a vanishing load whose direction daqp cannot resolve, and the
        bracketing stalls up to 1e-6 rad high. Solving the sub-grasps (two contacts in
        closed form) makes the value exact there.
        """
        values = []
        for drop in range(self.k):
            keep = [i for i in range(self.k) if i != drop]
            if self.k == 3:
                values.append(_mu0_two_scalar(p[keep].tolist(), n[keep].tolist(), 0.0))
            else:
                values.append(_sub_solver(self.k - 1).mu0(p[keep], n[keep]))
        return min(values)


class _Grasp:
    """The numbers of one grasp laid into the solver's fixed constraint pattern."""

    def __init__(self, solver: CasadiMu0Solver, p: np.ndarray, n: np.ndarray) -> None:
        self.solver, self.p, self.n, k = solver, p, n, solver.k
        arm = p - p.mean(axis=0)
        scale = max(float(np.sqrt((arm**2).sum(axis=1).mean())), 1e-12)  # conditioning only
        helper = np.eye(3)[np.argmin(np.abs(n), axis=1)]
        t1 = np.cross(n, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        self.tangents = np.stack([t1, np.cross(n, t1)], axis=1)  # (k, 2, 3)
        self.normal_rows = np.zeros((k, solver.n_vars))  # a_i = normal_rows[i] . f
        balance = np.zeros((6, solver.n_vars))
        for i in range(k):
            cols = slice(3 * i, 3 * i + 3)
            self.normal_rows[i, cols] = n[i]
            balance[0:3, cols] = np.eye(3)
            balance[3:6, cols] = _skew(arm[i] / scale)
        self.balance = balance
        # Internal forces f = Z y, Z an orthonormal basis of null(G): no equality rows left
        # (daqp fails on the redundant rows of G, e.g. rank 5 for two contacts), and
        # ||f|| = ||y||, so H = I.
        _, sing, vt = np.linalg.svd(balance)
        rank = int((sing > 1e-10 * sing[0]).sum())
        self.null = vt[rank:].T  # (3k, d)
        self.qp = solver.qp(self.null.shape[1])
        self.lp = solver.lp(self.null.shape[1])
        self.h = ca.DM.eye(self.null.shape[1])
        i, j = solver._pairs.T
        self.load = self.normal_rows[i] - solver.beta * self.normal_rows[j]
        self.directions = np.concatenate(
            [np.broadcast_to(solver._static, (k,) + solver._static.shape),
             np.broadcast_to(solver._adaptive0, (k,) + solver._adaptive0.shape)],
            axis=1,
        ).copy()  # (k, cuts, 2) in each contact's tangent basis
        self.next_slot = np.zeros(k, dtype=int)

    def matrix(self, weights: np.ndarray, theta: float) -> np.ndarray:
        s = self.solver
        a = np.zeros((s.n_rows, s.n_vars))
        a[s._row_norm] = weights @ self.normal_rows
        a[s._rows_load] = self.load
        c, si = np.cos(theta), np.sin(theta)
        for i in range(s.k):
            d = self.directions[i] @ self.tangents[i]  # (cuts, 3)
            rows = slice(s._rows_cut.start + i * s.cuts, s._rows_cut.start + (i + 1) * s.cuts)
            a[rows, 3 * i : 3 * i + 3] = c * d - si * self.n[i]  # cos th d.f - sin th a <= 0
        return a @ self.null

    def solve(self, weights: np.ndarray, theta: float | None) -> tuple[bool, np.ndarray | None]:
        """Solve the outer QP at ``theta`` (``None``: no cone rows).

        Returns ``(feasible, f)``: ``feasible`` is daqp's verdict on the polyhedron; ``f`` the
        returned force if it passes the check of every linear row, else None. A claimed
        success whose point fails the check counts in ``solver.rejected`` and is returned
        as infeasible.
        """
        s = self.solver
        uba = np.zeros(s.n_rows)
        uba[s._row_norm] = 1.0
        uba[s._rows_load] = np.inf
        lba = np.zeros(s.n_rows)
        lba[s._row_norm] = 1.0
        lba[s._rows_load] = s._lba_load
        lba[s._rows_cut] = -np.inf
        if theta is None:
            uba[s._rows_cut] = np.inf
        a = self.matrix(weights, 0.0 if theta is None else theta)
        s.solves += 1
        out = self.qp(h=self.h, a=a, lba=lba, uba=uba)
        success = bool(self.qp.stats().get("success", False))
        f = self.null @ np.asarray(out["x"]).ravel()
        if success and theta is not None and not self.inside_cuts(a, f):
            # daqp claims success for a point outside the polyhedron: ask HiGHS.
            s.highs_checks += 1
            out = self.lp(a=a, lba=lba, uba=uba)
            success = bool(self.lp.stats().get("success", False))
            f = self.null @ np.asarray(out["x"]).ravel()
            if success and not self.inside_cuts(a, f):
                success = False
        if not self.linear_ok(f, weights):
            s.rejected += success
            return False, None
        return success, f

    def inside_cuts(self, a: np.ndarray, f: np.ndarray) -> bool:
        """Whether ``f`` satisfies the cut rows (per unit force of a loaded contact)."""
        s = self.solver
        y = self.null.T @ f
        cuts = (a[s._rows_cut] @ y).reshape(s.k, s.cuts)
        size = np.linalg.norm(f.reshape(-1, 3), axis=1)
        loaded = size > UNLOADED * max(float(size.max()), 1e-300)
        return bool((cuts[loaded] / size[loaded, None]).max() <= 1e3 * CONE_TOLERANCE)

    def linear_ok(self, f: np.ndarray, weights: np.ndarray) -> bool:
        tol = VERIFY_TOLERANCE * max(1.0, float(np.abs(f).max()))
        a = self.normal_rows @ f
        return (
            np.abs(self.balance @ f).max() <= tol
            and abs(weights @ a - 1.0) <= tol
            and (self.load @ f >= np.where(np.isfinite(self.solver._lba_load), -tol, -np.inf)).all()
        )

    def angles(self, f: np.ndarray) -> np.ndarray:
        """The cone half-angle each contact's force needs (pi/2 where a_i <= 0, 0 where the
        force vanishes: with beta = 0 an unloaded contact needs no friction)."""
        forces = f.reshape(-1, 3)
        a = np.einsum("ij,ij->i", forces, self.n)
        tangential = np.linalg.norm(forces - a[:, None] * self.n, axis=1)
        size = np.linalg.norm(forces, axis=1)
        angle = np.where(a > 0.0, np.arctan2(tangential, a), np.pi / 2)
        return np.where(size <= UNLOADED * max(float(size.max()), 1e-300), 0.0, angle)

    def bracket(self, weights: np.ndarray) -> float:
        """The least cone half-angle admitting a force with ``weights . a = 1`` (pi/2: none)."""
        feasible, first = self.solve(weights, None)
        if not feasible or first is None:
            return np.pi / 2
        lower, upper = 0.0, float(self.angles(first).max())
        last, repeats = None, 0
        for _ in range(MAX_SOLVES):
            if upper - lower <= THETA_TOLERANCE:
                return upper
            theta = 0.5 * (lower + upper)
            repeats = repeats + 1 if theta == last else 0
            last = theta
            if repeats >= MAX_REPEATS:
                # Cuts refined MAX_REPEATS times at this theta and the solvers still return
                # points a hair outside the cones: accept theta within their tolerance.
                self.solver.tolerance_accepts += 1
                upper = theta
                continue
            feasible, f = self.solve(weights, theta)
            if f is not None:  # any verified point is an achievable angle
                need = self.angles(f)
                upper = min(upper, float(need.max()))
            if not feasible or f is None:
                lower = theta  # the polyhedron holds the cones: infeasible for them too
                continue
            if need.max() <= theta + CONE_TOLERANCE:
                upper = min(upper, theta)
                continue
            for i in np.nonzero(need > theta)[0]:
                self.refine(i, f[3 * i : 3 * i + 3])
        raise GraspError(
            f"CasadiMu0Solver did not converge in {MAX_SOLVES} QP solves: theta in [{lower}, {upper}]"
        )

    def refine(self, i: int, force: np.ndarray) -> bool:
        """Put a cut along contact i's tangential force direction into its next slot;
        False if a cut within 1e-9 rad of it is already there."""
        planar = self.tangents[i] @ force
        length = float(np.linalg.norm(planar))
        if length == 0.0:
            return False
        direction = planar / length
        if (self.directions[i] @ direction).max() >= 1.0 - 5e-19:
            return False
        slot = STATIC_CUTS + self.next_slot[i]
        self.directions[i, slot] = direction
        self.next_slot[i] = (self.next_slot[i] + 1) % ADAPTIVE_CUTS
        return True


@functools.lru_cache(maxsize=4)
def _sub_solver(k: int) -> CasadiMu0Solver:
    return CasadiMu0Solver(k, 0.0)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
