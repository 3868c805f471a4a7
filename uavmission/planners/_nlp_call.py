"""Calling a CasADi nlpsol without per-call conversions (shared by the MPC planners)."""

from __future__ import annotations

import casadi as ca
import numpy as np


class BufferedSolver:
    """An nlpsol called through CasADi's zero-copy buffer: the arguments and results live
    in preallocated numpy arrays. A plain call converts every input and output (the
    parameter vector holds thousands of slots, and ``lam_p`` as many) between numpy and
    DM, which cost ≈ 0.8 ms per solve (measured, gazebo-experiment-2)."""

    def __init__(self, solver: ca.Function, lbg: np.ndarray, ubg: np.ndarray,
                 lbx: np.ndarray, ubx: np.ndarray) -> None:
        self.solver = solver
        self.args = {n: np.zeros(solver.nnz_in(n)) for n in solver.name_in()}
        self.res = {n: np.zeros(solver.nnz_out(n)) for n in ("x", "f", "lam_x", "lam_g")}
        self.args["lbx"][:] = lbx
        self.args["ubx"][:] = ubx
        self.args["lbg"][:] = lbg
        self.args["ubg"][:] = ubg
        self._buf, self._trigger = solver.buffer()
        for n, a in self.args.items():
            self._buf.set_arg(solver.index_in(n), memoryview(a))
        for n, a in self.res.items():  # g and lam_p are not needed: left unset (not written)
            self._buf.set_res(solver.index_out(n), memoryview(a))

    def __call__(self, x0: np.ndarray, p: np.ndarray, lam_g0: np.ndarray,
                 lam_x0: np.ndarray) -> tuple[dict[str, np.ndarray], dict]:
        """Solve; returns (copies of x, f, lam_x, lam_g, the solver's stats)."""
        a = self.args
        a["x0"][:] = x0
        a["p"][:] = p
        a["lam_g0"][:] = lam_g0
        a["lam_x0"][:] = lam_x0
        self._trigger()
        try:
            stats = self._buf.stats()
        except Exception:  # casadi 3.8 stats() can throw after a failed evaluation
            stats = {"return_status": "stats unavailable", "success": False}
        return {n: v.copy() for n, v in self.res.items()}, stats
