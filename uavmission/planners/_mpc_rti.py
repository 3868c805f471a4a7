"""Real-time iteration (fast mode) for the coverage MPC: one SQP step per sample, written
out instead of going through ``nlpsol('sqpmethod')``.

The dynamics of (2.28) are linear (2.29), so the states are an affine function of the
controls, w = S u + s(x_0) with S = [I; Γ] constant. One CasADi function (SX, built once)
returns at the shifted guess the exact Hessian of the Lagrangian of the full NLP, the
objective gradient, and the inequality rows (speed, accel, area, no-fly, braking room)
with their Jacobian. Here, in numpy, they are condensed onto the 2N controls
(H_u = Sᵀ H_w S; the dynamics rows vanish), the Hessian is made positive definite by
eigenvalue reflection (|λ|, floored), and the dense QP

    min ½ δᵀ H_u δ + ∇fᵀ S δ   s.t.   lbg − g ≤ J S δ ≤ ubg − g,   |u + δ|_∞ ≤ a_max

is solved by a dense active-set solver through ``casadi.conic``. The step is accepted by a
backtracking line search that keeps only plans flown with projected controls that stay
feasible (area, no-fly zones, room to brake) and do not lower J below the shifted guess.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np

# Eigenvalues of the condensed Hessian are reflected and floored at this fraction of the
# largest (plus an absolute floor): a positive definite, well-conditioned QP.
_EIG_REL_FLOOR = 1e-3
_EIG_ABS_FLOOR = 1e-6
# Backtracking steps of the line search.
LINE_SEARCH = (1.0, 0.5, 0.25)
# How far inside the area and outside the no-fly zones the QP keeps the plan (m).
BACKOFF = 1e-2


def _openblas_local_threads():
    """numpy's OpenBLAS ``openblas_set_num_threads_local`` (thread-local count), if any.

    The RTI step's matrices are tiny (≤ 240), and on a loaded 2-core machine waking
    OpenBLAS' worker threads for them costs milliseconds (measured: a 30×30 ``eigh`` 15 ms
    right after CasADi work, 0.17 ms single-threaded), so the step runs single-threaded.
    """
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "*openblas*.so*"))
    for path in libs:
        try:
            fn = ctypes.CDLL(path).openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int]
        return fn
    return None


_SET_LOCAL_THREADS = _openblas_local_threads()


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """numpy's BLAS on one thread (this thread only) inside the block."""
    if _SET_LOCAL_THREADS is None:
        yield
        return
    old = _SET_LOCAL_THREADS(1)
    try:
        yield
    finally:
        _SET_LOCAL_THREADS(old)


@dataclass
class RTIStep:
    """Result of one QP: the step in the controls and the new inequality multipliers."""

    du: np.ndarray  # (N, 2) step in the controls
    lam_c: np.ndarray  # multipliers of the inequality rows
    ok: bool
    status: str


class RTISolver:
    """The QP data function, the condensing matrix and the QP solver of one mission."""

    def __init__(self, nlp: dict, lay, lbg: np.ndarray, ubg: np.ndarray, A: np.ndarray,
                 B: np.ndarray, max_accel: float, qp: str = "qpoases") -> None:
        n = lay.N
        self.N = n
        w, p = nlp["x"], nlp["p"]
        dyn_off, dyn_rows = lay.g_blocks["dyn"]
        keep = np.ones(lay.n_g, bool)
        keep[dyn_off : dyn_off + n * dyn_rows] = False
        self.rows = np.flatnonzero(keep)  # inequality rows of g
        # The QP imposes the area, braking-room and no-fly rows BACKOFF m inside: the plan
        # that is checked is the step flown with projected controls, which the linearised
        # (braking room, no-fly) and projected (limits) step misses by ~1e-4 m.
        lbg, ubg = lbg.copy(), ubg.copy()
        inner = [lay.g_extra]
        if "area" in lay.g_blocks:
            off, rows = lay.g_blocks["area"]
            inner.append(slice(off, off + n * rows))
        for sl in inner:
            ubg[sl] -= BACKOFF
        if "obs" in lay.g_blocks:
            off, rows = lay.g_blocks["obs"]
            lbg[off : off + n * rows] += BACKOFF
        lbg[lay.g_obs_term] += BACKOFF
        if "nofly" in lay.g_blocks:
            off, rows = lay.g_blocks["nofly"]
            sl = slice(off, off + n * rows)
            lbg[sl] = (np.sqrt(lbg[sl]) + BACKOFF) ** 2  # rows are squared distances
        self.lbc = lbg[self.rows]
        self.ubc = ubg[self.rows]
        gc = nlp["g"][self.rows.tolist()] if len(self.rows) else ca.SX(0, 1)
        lam = ca.SX.sym("lam", len(self.rows))
        # The dynamics rows are linear: they add nothing to the Hessian of the Lagrangian.
        lag = nlp["f"] + ca.dot(lam, gc)
        H = ca.densify(ca.hessian(lag, w)[0])
        grad = ca.densify(ca.gradient(nlp["f"], w))
        Jc = ca.densify(ca.jacobian(gc, w))
        fun = ca.Function("rti_qp_data", [w, p, lam], [H, grad, gc, Jc, nlp["f"]])
        self._f_fun = ca.Function("rti_f", [w, p], [nlp["f"]])
        # S: d w / d u (states x_1..x_N as functions of u_0..u_{N-1}), from (2.29).
        S = np.zeros((6 * n, 2 * n))
        S[: 2 * n, : 2 * n] = np.eye(2 * n)
        for j in range(n):  # x_{j+1} depends on u_i, i ≤ j, through A^{j-i} B
            Ak = np.eye(4)
            for i in range(j, -1, -1):
                S[2 * n + 4 * j : 2 * n + 4 * j + 4, 2 * i : 2 * i + 2] = Ak @ B
                Ak = Ak @ A
        self.S = S
        self._Sx = np.ascontiguousarray(S[2 * n :])
        self.max_accel = float(max_accel)
        m = len(self.rows)
        nw, nu = 6 * n, 2 * n
        # Buffers: CasADi reads and writes these numpy arrays in place (column-major, so
        # a C-order (cols, rows) array holds a matrix's transpose).
        self._w = np.zeros(nw)
        self._p = np.zeros(lay.n_p)
        self._lam = np.zeros(m)
        self._H = np.zeros((nw, nw))
        self._grad = np.zeros(nw)
        self._g = np.zeros(m)
        self._JT = np.zeros((nw, m))
        self._f = np.zeros(1)
        self._fun = fun  # keep alive: the buffer refers to it
        self._buf, self._trig = fun.buffer()
        for i, a in enumerate((self._w, self._p, self._lam)):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self._H, self._grad, self._g, self._JT, self._f)):
            self._buf.set_res(i, memoryview(a))

        qp_opts: dict = {"error_on_fail": False}
        if qp == "qpoases":
            qp_opts.update({"printLevel": "none", "sparse": False})
        elif qp == "qrqp":
            qp_opts.update({"print_iter": False, "print_header": False, "print_info": False})
        self.qp = ca.conic("rti_qp", qp, {"h": ca.Sparsity.dense(nu, nu),
                                          "a": ca.Sparsity.dense(m, nu)}, qp_opts)
        self._q_in = {name: np.zeros(size) for name, size in (
            ("h", nu * nu), ("g", nu), ("a", m * nu), ("lba", m), ("uba", m), ("lbx", nu),
            ("ubx", nu), ("x0", nu), ("lam_x0", nu), ("lam_a0", m))}
        self._q_out = {"x": np.zeros(nu), "cost": np.zeros(1), "lam_a": np.zeros(m),
                       "lam_x": np.zeros(nu)}
        self._qbuf, self._qtrig = self.qp.buffer()
        for name, arr in self._q_in.items():
            self._qbuf.set_arg(self.qp.index_in(name), memoryview(arr))
        for name in ("q", "p"):  # unused parametric inputs of the conic interface
            if self.qp.nnz_in(name) == 0:
                self._qbuf.set_arg(self.qp.index_in(name), memoryview(np.zeros(0)))
        for name, arr in self._q_out.items():
            self._qbuf.set_res(self.qp.index_out(name), memoryview(arr))
        self._fw = np.zeros(nw)
        self._fp = np.zeros(lay.n_p)
        self._fo = np.zeros(1)
        self._fbuf, self._ftrig = self._f_fun.buffer()
        self._fbuf.set_arg(0, memoryview(self._fw))
        self._fbuf.set_arg(1, memoryview(self._fp))
        self._fbuf.set_res(0, memoryview(self._fo))
        self.f_guess = float("nan")

    def step(self, w: np.ndarray, params: np.ndarray, lam_c: np.ndarray) -> RTIStep:
        """The QP step at the (dynamically consistent) guess w."""
        n = self.N
        self._w[:] = w
        self._p[:] = params
        self._lam[:] = lam_c
        self._trig()
        self.f_guess = float(self._f[0])
        if not (np.all(np.isfinite(self._H)) and np.all(np.isfinite(self._JT))
                and np.all(np.isfinite(self._grad)) and np.all(np.isfinite(self._g))):
            return RTIStep(np.zeros((n, 2)), lam_c, False, "non-finite QP data")
        # w = [u; Sx u + s]: the objective and every row but accel depend on the states
        # only, and accel on u only, so ∇²L has no u-x block and H_u = H_uu + Sxᵀ H_xx Sx.
        Sx = self._Sx
        nu = 2 * n
        q = self._q_in
        with single_threaded_blas():
            Hu = self._H[:nu, :nu] + Sx.T @ self._H[nu:, nu:] @ Sx
            Hu = 0.5 * (Hu + Hu.T)
            ev, V = np.linalg.eigh(Hu)
            floor = max(_EIG_REL_FLOOR * float(np.max(np.abs(ev))), _EIG_ABS_FLOOR)
            ev = np.maximum(np.abs(ev), floor)  # eigenvalue reflection, floored
            q["h"][:] = ((V * ev) @ V.T).ravel()
            q["g"][:] = self._grad[:nu] + Sx.T @ self._grad[nu:]
            # (J S)ᵀ row-major = J S column-major, as conic reads it. (Dense products:
            # at these sizes faster than exploiting the block or sparse structure.)
            q["a"][:] = (self._JT[:nu] + Sx.T @ self._JT[nu:]).ravel()
        q["lba"][:] = self.lbc - self._g
        q["uba"][:] = self.ubc - self._g
        u = w[: 2 * n]
        q["lbx"][:] = -self.max_accel - u
        q["ubx"][:] = self.max_accel - u
        self._qtrig()
        stats = self._qbuf.stats()
        ok = bool(stats.get("success", False))
        dU = self._q_out["x"].copy()
        lam = self._q_out["lam_a"].copy()
        ok = ok and bool(np.all(np.isfinite(dU)) and np.all(np.isfinite(lam)))
        return RTIStep(dU.reshape(n, 2), lam, ok, str(stats.get("return_status", "")))

    def objective(self, w: np.ndarray, params: np.ndarray) -> float:
        """f = −J at w."""
        self._fw[:] = w
        self._fp[:] = params
        self._ftrig()
        return float(self._fo[0])
