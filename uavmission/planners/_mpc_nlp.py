"""The coverage MPC's NLP (2.28), built once per mission as a CasADi SX graph.

Decision vector w = [u_0 .. u_{N-1}, x_1 .. x_N] (stage-major), x_0 is a parameter
(the measured state), so the dynamics are N equality blocks. Every constraint block is
indexed by stage (N rows of m entries each), which makes the shift warm start (1.4)-(1.5)
of both the primal and the multipliers a row roll of each block.

The objective is (2.11) divided by π r² max h (docs/formulation.md):

    J = Σ_{j=1..N} h(φ_j)/h_max − λ (P^B + P^H) + w_T F(φ_N) − w_A ρ(φ_N)

(the extended form also subtracts w_R mean_j ρ_r(φ_j − ref_j), a pull toward a per-stage
reference, w_R = 0 unless a sweep is followed: planners/sweep.py), with the penalty
(2.18) p = exp(γ/r² (4r² − d²)) − 1 whose exponent is at most 4γ (no overflow is
possible; far pairs underflow harmlessly to p = −1), squared norms in every constraint
(no sqrt, so no NaN derivative at v = 0), F the smoothed uncovered-mass field
(a sum of Gaussian bumps whose centres and heights are parameters) and ρ a pseudo-Huber
pull toward a target point. ``objective_numpy`` is an independent numpy implementation
of the same J used by the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from uavmission.core.mixture import GaussianMixture


@dataclass(frozen=True)
class NLPSpec:
    """Everything fixed for the whole mission."""

    mixture: GaussianMixture
    h_max: float
    radius: float
    max_speed: float
    max_accel: float
    A: np.ndarray  # (4, 4) (2.29)
    B: np.ndarray  # (4, 2)
    horizon: int
    lam: float  # normalised λ
    gamma: float  # normalised γ (exponent γ/r² (4r² − d²))
    past_slots: int  # shared slots, every stage sees all of them (reference mode)
    extended: bool
    bumps: int
    bump_sigma: float
    attractor_scale: float  # L of the pseudo-Huber pull (m)
    field_weights: tuple[float, ...] = ()  # (N,) stage weights of field and attractor
    # Bounded mode: slots per stage (N,), each stage j sees only its own slots, those
    # within reach of φ_j; empty = shared ``past_slots`` for every stage.
    stage_slots: tuple[int, ...] = ()
    halfplanes: tuple[np.ndarray, np.ndarray] | None = None  # (A (nA,2), b (nA,)) area
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (cx, cy, R+margin)
    # Axis-aligned edges of the area as bounds on the predicted positions (lbx/ubx) rather
    # than constraint rows: IPOPT treats a bound with no slack and no row of the KKT system
    # (the RTI step needs rows, so it keeps them).
    area_bounds: bool = False
    # Map components the NLP sees per solve, as parameters: 0 = the whole mixture built
    # into the expression (exact); K > 0 = K slots filled every solve with the components
    # of highest peak density within reach (:func:`density_slots`), so the NLP's size and
    # its per-step cost stop growing with the map's component count.
    density_slots: int = 0
    # Fleet: slots for the other vehicles' predicted horizons (0: a single vehicle, the
    # NLP is exactly the single-vehicle one). Each other vehicle o has N predicted
    # positions q_{o,1..N}; their footprints enter every stage's overlap sum (so two
    # vehicles do not plan to cover the same ground) and stage j keeps
    # ‖φ_j − q_{o,j}‖² ≥ s_o (the squared separation, a parameter; 0 disables it).
    others: int = 0
    # Obstacle slots per stage (0: none): holes, no-fly polygons and the pockets of a
    # non-convex area, as convex pieces.  Half-plane set k (k = 0..N) holds M separating
    # half-planes a·φ ≥ b of the pieces nearest the guess φ̂_k (φ̂_0 = the measured
    # position; a, b parameters set before each solve, so the NLP is built once; a = 0,
    # b = −1 disables a slot).  Stage j keeps φ_j in sets j−1 and j, so the chord
    # φ_{j−1}φ_j lies in set j−1's half-planes and misses every piece; the last stage
    # also keeps the room to brake before set N's half-planes.
    obstacle_slots: int = 0

    @property
    def slot_offsets(self) -> list[tuple[int, int]]:
        """(first slot, count) of each stage's past slots in the slot arrays."""
        if not self.stage_slots:
            return [(0, self.past_slots)] * self.horizon
        starts = np.concatenate([[0], np.cumsum(self.stage_slots)[:-1]])
        return [(int(a), int(c)) for a, c in zip(starts, self.stage_slots, strict=True)]

    @property
    def n_slots(self) -> int:
        return int(sum(self.stage_slots)) if self.stage_slots else self.past_slots

    @property
    def n_area(self) -> int:
        """Half-planes of the area (each one a terminal braking row)."""
        return 0 if self.halfplanes is None else int(self.halfplanes[0].shape[0])

    @property
    def bound_halfplanes(self) -> np.ndarray:
        """Indices of the area's half-planes imposed as variable bounds."""
        if self.halfplanes is None or not self.area_bounds:
            return np.zeros(0, int)
        Ah = self.halfplanes[0]
        axis = np.isclose(np.abs(Ah).max(axis=1), 1.0, rtol=0.0, atol=1e-12)
        axis &= np.isclose(np.abs(Ah).min(axis=1), 0.0, rtol=0.0, atol=1e-12)
        return np.flatnonzero(axis)

    @property
    def row_halfplanes(self) -> np.ndarray:
        """Indices of the area's half-planes imposed as constraint rows on every stage."""
        return np.setdiff1d(np.arange(self.n_area), self.bound_halfplanes)

    @property
    def n_circles(self) -> int:
        return int(self.circles.shape[0])


@dataclass(frozen=True)
class Layout:
    """Offsets of the blocks of w, p and g."""

    N: int
    n_w: int
    n_p: int
    # parameter slices
    p_x0: slice
    p_past_ab: slice  # (2 per slot) linear coefficients of the slot exponents
    p_past_c: slice  # (1 per slot) constant of the slot exponents
    p_past_wsum: slice  # (1) Σ of the slot weights (the thesis form's constant)
    p_bump_ab: slice
    p_bump_c: slice
    p_term_w: slice
    p_att_xy: slice
    p_att_w: slice
    p_ref_xy: slice  # (2 N, extended) a per-stage reference φ_j should follow (sweep.py)
    p_ref_w: slice  # (1, extended) its weight, 0 = none
    p_dens: slice  # (6 per density slot) [norm, μx, μy, Pxx, Pxy, Pyy]
    p_oth_xy: slice  # (2 N per other vehicle) predicted positions, stage-major per vehicle
    p_oth_c: slice  # (1 per other) exponent constant of its footprints' overlap terms
    p_oth_sep: slice  # (1 per other) squared separation, 0 = none
    p_obs: slice  # (3 per set k = 0..N and slot) [ax, ay, b] of a·φ ≥ b, set-major
    # constraint blocks: name -> (offset, rows per stage); every block has N stages
    g_blocks: dict[str, tuple[int, int]]
    g_extra: slice  # non-stage rows (terminal braking), not shifted
    g_obs_term: slice  # terminal braking room before the last stage's obstacle half-planes
    n_g: int

    def split_w(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(U (N, 2), X (N, 4) = x_1..x_N) from the decision vector."""
        n = self.N
        return w[: 2 * n].reshape(n, 2), w[2 * n :].reshape(n, 4)

    def join_w(self, U: np.ndarray, X: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(U, float).ravel(), np.asarray(X, float).ravel()])


def make_layout(spec: NLPSpec) -> Layout:
    n = spec.horizon
    off = 0

    def take(k: int) -> slice:
        nonlocal off
        s = slice(off, off + k)
        off += k
        return s

    p_x0 = take(4)
    p_past_ab = take(2 * spec.n_slots)
    p_past_c = take(spec.n_slots)
    p_past_wsum = take(1)
    nb = spec.bumps if spec.extended else 0
    p_bump_ab = take(2 * nb)
    p_bump_c = take(nb)
    ne = 1 if spec.extended else 0
    p_term_w = take(ne)
    p_att_xy = take(2 * ne)
    p_att_w = take(ne)
    p_ref_xy = take(2 * n * ne)
    p_ref_w = take(ne)
    p_dens = take(DENSITY_FIELDS * spec.density_slots)
    p_oth_xy = take(2 * n * spec.others)
    p_oth_c = take(spec.others)
    p_oth_sep = take(spec.others)
    p_obs = take(3 * (n + 1) * spec.obstacle_slots)
    n_p = off

    blocks: dict[str, tuple[int, int]] = {}
    goff = 0
    for name, rows in (
        ("dyn", 4),
        ("speed", 1),
        ("accel", 1),
        ("area", len(spec.row_halfplanes)),
        ("nofly", spec.n_circles),
        ("sep", spec.others),
        ("obs", 2 * spec.obstacle_slots),
    ):
        if rows:
            blocks[name] = (goff, rows)
            goff += n * rows
    g_extra = slice(goff, goff + spec.n_area)
    goff += spec.n_area
    g_obs_term = slice(goff, goff + spec.obstacle_slots)
    goff += spec.obstacle_slots
    return Layout(
        N=n,
        n_w=6 * n,
        n_p=n_p,
        p_x0=p_x0,
        p_past_ab=p_past_ab,
        p_past_c=p_past_c,
        p_past_wsum=p_past_wsum,
        p_bump_ab=p_bump_ab,
        p_bump_c=p_bump_c,
        p_term_w=p_term_w,
        p_att_xy=p_att_xy,
        p_att_w=p_att_w,
        p_ref_xy=p_ref_xy,
        p_ref_w=p_ref_w,
        p_dens=p_dens,
        p_oth_xy=p_oth_xy,
        p_oth_c=p_oth_c,
        p_oth_sep=p_oth_sep,
        p_obs=p_obs,
        g_blocks=blocks,
        g_extra=g_extra,
        g_obs_term=g_obs_term,
        n_g=goff,
    )


DENSITY_FIELDS = 6  # per density slot: norm, μx, μy, Pxx, Pxy, Pyy (P = Σ⁻¹)


def density_tables(mix: GaussianMixture) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per component: w_i / (2π √det Σ_i) (its peak), Σ_i⁻¹ (2, 2) and its largest
    standard deviation √λ_max(Σ_i) (for the reach test of :func:`density_slots`)."""
    prec = np.linalg.inv(mix.covs)
    norm = mix.weights / (2.0 * np.pi * np.sqrt(np.linalg.det(mix.covs)))
    spread = np.sqrt(np.linalg.eigvalsh(mix.covs)[:, -1])
    return norm, prec, spread


def density_slots(mix: GaussianMixture, tables: tuple[np.ndarray, np.ndarray, np.ndarray],
                  position: np.ndarray, reach: float, slots: int) -> np.ndarray:
    r"""The density parameters of one solve: the ``slots`` components whose density can
    matter within ``reach`` of ``position``.

    Each component is scored by an upper bound of its density on the reachable disc,

    .. math:: s_i = \frac{w_i}{2\pi\sqrt{|\Sigma_i|}}
              \exp\!\Big(-\frac{\max(0, \|\mu_i - p\| - R)^2}{2\lambda_{max}(\Sigma_i)}\Big),

    and the highest ``slots`` fill the slots (ties by index); unused slots get norm 0.

    Parameters
    ----------
    mix : GaussianMixture
        The map h (2.1).
    tables : tuple of numpy.ndarray
        :func:`density_tables` of ``mix``.
    position : numpy.ndarray
        (2,) where the horizon starts (m).
    reach : float
        Radius R the horizon can reach (m).
    slots : int
        K.

    Returns
    -------
    numpy.ndarray
        (DENSITY_FIELDS · K,) parameter values.
    """
    norm, prec, spread = tables
    gap = np.maximum(np.linalg.norm(mix.means - position[None, :2], axis=1) - reach, 0.0)
    score = norm * np.exp(-0.5 * (gap / spread) ** 2)
    pick = np.argsort(-score, kind="stable")[:slots]
    out = np.zeros((slots, DENSITY_FIELDS))
    out[: len(pick), 0] = norm[pick]
    out[: len(pick), 1:3] = mix.means[pick]
    out[: len(pick), 3] = prec[pick, 0, 0]
    out[: len(pick), 4] = prec[pick, 0, 1]
    out[: len(pick), 5] = prec[pick, 1, 1]
    return out.ravel()


def _slot_density_sx(p_dens: ca.SX, slots: int, p: ca.SX) -> ca.SX:
    """Σ over the density slots of norm · exp(−½ (p − μ)ᵀ P (p − μ)) as an SX expression."""
    out = 0
    for k in range(slots):
        c = p_dens[DENSITY_FIELDS * k: DENSITY_FIELDS * (k + 1)]
        dx = p[0] - c[1]
        dy = p[1] - c[2]
        out = out + c[0] * ca.exp(-0.5 * (c[3] * dx * dx + 2.0 * c[4] * dx * dy
                                          + c[5] * dy * dy))
    return out


def _slot_density_numpy(values: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """:func:`_slot_density_sx` for positions (n, 2)."""
    c = np.asarray(values, float).reshape(-1, DENSITY_FIELDS)
    d = pos[:, None, :] - c[None, :, 1:3]
    q = c[:, 3] * d[..., 0] ** 2 + 2.0 * c[:, 4] * d[..., 0] * d[..., 1] + c[:, 5] * d[..., 1] ** 2
    return np.sum(c[:, 0] * np.exp(-0.5 * q), axis=1)


def _mixture_density_sx(mix: GaussianMixture, p: ca.SX) -> ca.SX:
    """h(p) (2.1) as an SX expression; exponents are ≤ 0 by construction."""
    out = 0
    prec = np.linalg.inv(mix.covs)
    norm = mix.weights / (2.0 * np.pi * np.sqrt(np.linalg.det(mix.covs)))
    for i in range(mix.n_components):
        dx = p[0] - mix.means[i, 0]
        dy = p[1] - mix.means[i, 1]
        q = prec[i, 0, 0] * dx * dx + 2.0 * prec[i, 0, 1] * dx * dy + prec[i, 1, 1] * dy * dy
        out = out + norm[i] * ca.exp(-0.5 * q)
    return out


SOFT_FLOOR_EPS = 0.05
# The area's half-planes are imposed this much inside (m): IPOPT relaxes constraint bounds
# by ~1e-8 relative (bound_relax_factor), which must not put a row outside the area.
AREA_MARGIN = 1e-6


def _soft_floor(z):
    """Smooth max(z, 0): (z + sqrt(z² + ε²)) / 2, sqrt argument ≥ ε² > 0."""
    return 0.5 * (z + (z * z + SOFT_FLOOR_EPS**2) ** 0.5)


def build_nlp(spec: NLPSpec) -> tuple[dict, Layout, np.ndarray, np.ndarray]:
    """The NLP dict {x, p, f, g} for nlpsol plus the layout and the bounds lbg, ubg.

    f is −J (nlpsol minimises).
    """
    lay = make_layout(spec)
    n = spec.horizon
    w = ca.SX.sym("w", lay.n_w)
    p = ca.SX.sym("p", lay.n_p)
    U = ca.reshape(w[: 2 * n], 2, n)  # column j = u_j
    X = ca.reshape(w[2 * n :], 4, n)  # column j-1 = x_j
    x0 = p[lay.p_x0]
    r = spec.radius

    pos = [X[0:2, j] for j in range(n)]  # φ_1 .. φ_N
    if spec.density_slots:
        pd = p[lay.p_dens]
        dens = [_slot_density_sx(pd, spec.density_slots, pos[j]) / spec.h_max
                for j in range(n)]
    else:
        dens = [_mixture_density_sx(spec.mixture, pos[j]) / spec.h_max for j in range(n)]
    g_over = spec.gamma / (r * r)
    # Offsets δ_j = φ_j − φ_k from the measured position: the slot and bump exponents are
    # affine in δ_j plus one shared quadratic (see encode_past), so each slot costs one
    # exp and a few products instead of a squared distance.
    dlt = [pos[j] - x0[0:2] for j in range(n)]
    d2 = [dlt[j][0] ** 2 + dlt[j][1] ** 2 for j in range(n)]
    pab = p[lay.p_past_ab]
    pc = p[lay.p_past_c]

    def overlaps(j: int, qx: ca.SX, qy: ca.SX) -> ca.SX:
        """exp(γ/r² (4r² − |φ_j − q|²)) for a column of points q, exponent ≤ 4γ."""
        dd = (pos[j][0] - qx) ** 2 + (pos[j][1] - qy) ** 2
        return ca.exp(g_over * (4.0 * r * r - dd))

    def past(j: int) -> ca.SX | float:
        """Σ_i w_i exp(γ/r² (4r² − |φ_j − q_i|²)) over stage j's slots (2.14)."""
        first, count = spec.slot_offsets[j]
        if count == 0:
            return 0
        a = pab[2 * first : 2 * (first + count) : 2]
        b = pab[2 * first + 1 : 2 * (first + count) : 2]
        c = pc[first : first + count]
        return ca.sum1(ca.exp(c + a * dlt[j][0] + b * dlt[j][1] - g_over * d2[j]))

    if spec.others:
        oxy = p[lay.p_oth_xy]
        ocx = ca.vertcat(*[oxy[2 * (o * n + lj)] for o in range(spec.others)
                           for lj in range(n)])
        ocy = ca.vertcat(*[oxy[2 * (o * n + lj) + 1] for o in range(spec.others)
                           for lj in range(n)])
        occ = ca.vertcat(*[p[lay.p_oth_c][o] for o in range(spec.others) for _ in range(n)])

    J = 0
    for j in range(n):
        ob = past(j)  # P^B (2.14) terms (+ weights)
        if spec.others:
            # The other vehicles' predicted footprints: exp(c_o − γ/r² |φ_j − q|²).
            dd = (pos[j][0] - ocx) ** 2 + (pos[j][1] - ocy) ** 2
            ob = ob + ca.sum1(ca.exp(occ - g_over * dd))
        # P^H (2.15) terms: pairs i < j inside the horizon.
        oh = ca.sum1(overlaps(j, X[0, :j].T, X[1, :j].T)) if j else 0
        if spec.extended:
            # Gain form: stage j is worth h(φ_j)/h_max times the fresh fraction of its
            # footprint, 1 − λ Σ overlaps, floored smoothly at 0 (a covered stage is worth
            # nothing, not less). The overlaps are (2.18) + 1, so far pairs add nothing.
            J = J + dens[j] * _soft_floor(1.0 - spec.lam * (ob + oh))
        else:
            # (2.11): π r² h (2.16) − λ (P^B + P^H) with p = (2.18) = overlap − 1.
            J = J + dens[j] - spec.lam * (ob + oh - j)
    if not spec.extended:
        J = J + spec.lam * p[lay.p_past_wsum][0]  # the −1 of (2.18) in P^B: a constant

    if spec.extended:
        J = J + _field_and_attractor(spec, lay, p, pos, dlt, d2)
    g, lbg, ubg = _constraints(spec, lay, X, U, x0, p)
    nlp = {"x": w, "p": p, "f": -J, "g": ca.vertcat(*g) if g else ca.SX(0, 1)}
    return nlp, lay, lbg, ubg


def _field_and_attractor(spec: NLPSpec, lay: Layout, p: ca.SX, pos: list, dlt: list,
                         d2: list) -> ca.SX:
    """The extended objective's field reward minus its attractor, on the stages weighted
    by ``field_weights`` (sum 1): on every stage (default) arriving sooner pays, so the plan
    does not park its last point on a reachable peak and creep (a terminal-only reward
    does that)."""
    bab = p[lay.p_bump_ab]
    bc = p[lay.p_bump_c]
    axy = p[lay.p_att_xy]
    inv2s2 = 1.0 / (2.0 * spec.bump_sigma**2)
    field_val = 0
    rho = 0
    for j, wj in enumerate(spec.field_weights):
        if wj == 0.0:
            continue
        q = pos[j]
        fj = ca.sum1(ca.exp(bc + bab[0::2] * dlt[j][0] + bab[1::2] * dlt[j][1]
                            - inv2s2 * d2[j]))
        field_val = field_val + wj * fj
        dd = (q[0] - axy[0]) ** 2 + (q[1] - axy[1]) ** 2
        rho = rho + wj * (ca.sqrt(1.0 + dd / spec.attractor_scale**2) - 1.0)  # arg ≥ 1
    # The per-stage reference: a pseudo-Huber of scale r on ‖φ_j − ref_j‖, mean over stages.
    ref = p[lay.p_ref_xy]
    track = 0
    for j, q in enumerate(pos):
        dd = (q[0] - ref[2 * j]) ** 2 + (q[1] - ref[2 * j + 1]) ** 2
        track = track + (ca.sqrt(1.0 + dd / spec.radius**2) - 1.0) / len(pos)
    return (p[lay.p_term_w][0] * field_val - p[lay.p_att_w][0] * rho
            - p[lay.p_ref_w][0] * track)


def _constraints(spec: NLPSpec, lay: Layout, X: ca.SX, U: ca.SX, x0: ca.SX,
                 p: ca.SX | None = None) -> tuple[list, np.ndarray, np.ndarray]:
    """g and its bounds: the dynamics (2.29), ‖v‖² ≤ v_max², ‖u‖² ≤ a_max², the area's
    half-planes, the no-fly circles and the terminal braking room."""
    n = spec.horizon
    A = ca.DM(spec.A)
    B = ca.DM(spec.B)
    g = [None] * lay.n_g
    inf = np.inf
    lbg = np.zeros(lay.n_g)
    ubg = np.zeros(lay.n_g)

    def put(block: str, j: int, exprs: list, lo: float, hi: float) -> None:
        off, rows = lay.g_blocks[block]
        for k, e in enumerate(exprs):
            idx = off + j * rows + k
            g[idx] = e
            lbg[idx] = lo
            ubg[idx] = hi

    vmax2 = spec.max_speed**2
    amax2 = spec.max_accel**2
    prev = x0
    for j in range(n):
        xn = X[:, j]
        dyn = xn - (A @ prev + B @ U[:, j])
        put("dyn", j, [dyn[k] for k in range(4)], 0.0, 0.0)
        put("speed", j, [xn[2] ** 2 + xn[3] ** 2], -inf, vmax2)  # ‖v_j‖² ≤ v_max²
        put("accel", j, [U[0, j] ** 2 + U[1, j] ** 2], -inf, amax2)  # ‖u_j‖² ≤ a_max²
        rows_k = spec.row_halfplanes
        if len(rows_k):
            Ah, bh = spec.halfplanes
            put("area", j, [Ah[k, 0] * xn[0] + Ah[k, 1] * xn[1] for k in rows_k], -inf, 0.0)
            off, rows = lay.g_blocks["area"]
            ubg[off + j * rows : off + (j + 1) * rows] = bh[rows_k] - AREA_MARGIN
        if spec.n_circles:
            exprs = [
                (xn[0] - c[0]) ** 2 + (xn[1] - c[1]) ** 2 for c in spec.circles
            ]
            off, rows = lay.g_blocks["nofly"]
            for k, e in enumerate(exprs):
                g[off + j * rows + k] = e
                lbg[off + j * rows + k] = spec.circles[k, 2] ** 2
                ubg[off + j * rows + k] = inf
        if spec.others and p is not None:
            oxy = p[lay.p_oth_xy]
            sep = p[lay.p_oth_sep]
            exprs = [(xn[0] - oxy[2 * (o * n + j)]) ** 2 + (xn[1] - oxy[2 * (o * n + j) + 1]) ** 2
                     - sep[o] for o in range(spec.others)]
            put("sep", j, exprs, 0.0, inf)
        if spec.obstacle_slots and p is not None:
            # xn = φ_{j+1}: in half-plane sets j (the chord from φ_j) and j + 1 (its own).
            po = p[lay.p_obs]
            exprs = []
            for k in (j, j + 1):
                base = 3 * spec.obstacle_slots * k
                exprs += [po[base + 3 * m] * xn[0] + po[base + 3 * m + 1] * xn[1]
                          - po[base + 3 * m + 2] for m in range(spec.obstacle_slots)]
            put("obs", j, exprs, AREA_MARGIN, inf)
        prev = xn
    if spec.n_area:
        # Terminal braking room: the normal velocity toward each edge can be cancelled at
        # a_max before the edge, so the next horizon stays feasible (recursive feasibility).
        Ah, bh = spec.halfplanes
        xn = X[:, n - 1]
        for k in range(spec.n_area):
            vn = Ah[k, 0] * xn[2] + Ah[k, 1] * xn[3]
            room = ca.fmax(vn, 0.0) ** 2 / (2.0 * spec.max_accel)
            idx = lay.g_extra.start + k
            g[idx] = Ah[k, 0] * xn[0] + Ah[k, 1] * xn[1] + room
            lbg[idx] = -inf
            ubg[idx] = bh[k] - AREA_MARGIN
    if spec.obstacle_slots and p is not None:
        # The same braking room before each of the last stage's obstacle half-planes.
        po = p[lay.p_obs]
        xn = X[:, n - 1]
        base = 3 * spec.obstacle_slots * n
        for m in range(spec.obstacle_slots):
            ax, ay, b = po[base + 3 * m], po[base + 3 * m + 1], po[base + 3 * m + 2]
            toward = ca.fmax(-(ax * xn[2] + ay * xn[3]), 0.0)
            idx = lay.g_obs_term.start + m
            g[idx] = ax * xn[0] + ay * xn[1] - b - toward**2 / (2.0 * spec.max_accel)
            lbg[idx] = AREA_MARGIN
            ubg[idx] = inf
    return g, lbg, ubg


def variable_bounds(spec: NLPSpec, lay: Layout) -> tuple[np.ndarray, np.ndarray]:
    """(lbx, ubx) of w: the axis-aligned area edges on x_1..x_N's positions (the margin
    as for the rows), free elsewhere."""
    lbx = np.full(lay.n_w, -np.inf)
    ubx = np.full(lay.n_w, np.inf)
    n = spec.horizon
    for k in spec.bound_halfplanes:
        a, b = spec.halfplanes[0][k], spec.halfplanes[1][k] - AREA_MARGIN
        axis = int(np.argmax(np.abs(a)))  # a = ±e_axis: ±p_axis ≤ b
        idx = 2 * n + 4 * np.arange(n) + axis
        if a[axis] > 0:
            ubx[idx] = np.minimum(ubx[idx], b)
        else:
            lbx[idx] = np.maximum(lbx[idx], -b)
    return lbx, ubx


# ------------------------------------------------------------------ slot parameters
# Exponent constant of an empty slot or bump: exp(EMPTY_C − …) is 0 for every purpose
# (< 1e-130) without underflowing to a subnormal (whose libm path is slow).
EMPTY_C = -300.0


def _encode(origin: np.ndarray, xy: np.ndarray, weight: np.ndarray, k: float,
            offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """w exp(offset − k |φ − q|²) = exp(c + a·δ − k |δ|²) with δ = φ − origin:
    a = 2k (q − origin), c = log w + offset − k |q − origin|². A zero weight is an empty
    slot: (0, EMPTY_C)."""
    d = np.asarray(xy, float) - np.asarray(origin, float)[:2]
    w = np.asarray(weight, float)
    used = w > 0.0
    ab = np.where(used[:, None], 2.0 * k * d, 0.0)
    logw = np.log(np.where(used, w, 1.0))
    c = np.where(used, logw + offset - k * np.sum(d * d, axis=1), EMPTY_C)
    return ab, c


def _decode(origin: np.ndarray, ab: np.ndarray, c: np.ndarray, k: float,
            offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``_encode``: (points (S, 2), weights (S,)); empty slots get weight 0.
    (A used slot may have c below EMPTY_C — a far point — but then a ≠ 0.)"""
    ab = np.asarray(ab, float).reshape(-1, 2)
    c = np.asarray(c, float)
    d = ab / (2.0 * k)
    used = np.any(ab != 0.0, axis=1) | (c != EMPTY_C)
    logw = np.where(used, c - offset + k * np.sum(d * d, axis=1), 0.0)
    return np.asarray(origin, float)[:2] + d, np.where(used, np.exp(logw), 0.0)


def encode_past(spec: NLPSpec, origin: np.ndarray, xy: np.ndarray, weight: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Slot parameters (ab (S, 2), c (S,)) of past points xy with weights (0 = empty):
    w exp(γ/r² (4r² − |φ − q|²)) = exp(c + a·δ − γ/r² |δ|²), δ = φ − origin (the measured
    position), so the exponent is the overlap's own and never exceeds 4γ + log w."""
    k = spec.gamma / spec.radius**2
    return _encode(origin, xy, weight, k, 4.0 * spec.gamma)


def decode_past(spec: NLPSpec, lay: Layout, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points (S, 2), weights (S,)) of the past slots in parameter vector p."""
    k = spec.gamma / spec.radius**2
    return _decode(p[lay.p_x0], p[lay.p_past_ab], p[lay.p_past_c], k, 4.0 * spec.gamma)


def encode_bumps(spec: NLPSpec, origin: np.ndarray, xy: np.ndarray, height: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Bump parameters: A exp(−|φ − c|² / 2σ²) = exp(κ + α·δ − |δ|² / 2σ²)."""
    return _encode(origin, xy, height, 0.5 / spec.bump_sigma**2)


def decode_bumps(spec: NLPSpec, lay: Layout, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _decode(p[lay.p_x0], p[lay.p_bump_ab], p[lay.p_bump_c], 0.5 / spec.bump_sigma**2)


# --------------------------------------------------------------------------- numpy twin
def penalty_numpy(a: np.ndarray, b: np.ndarray, r: float, gamma: float) -> np.ndarray:
    d2 = np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=-1)
    return np.expm1((gamma / (r * r)) * (4.0 * r * r - d2))


def rollout(A: np.ndarray, B: np.ndarray, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """x_1 .. x_N of x_{j+1} = A x_j + B u_j (2.29), shape (N, 4)."""
    out = np.empty((len(U), 4))
    x = np.asarray(x0, float)
    for j, u in enumerate(U):
        x = A @ x + B @ u
        out[j] = x
    return out


def objective_numpy(spec: NLPSpec, lay: Layout, X: np.ndarray, p: np.ndarray) -> float:
    """J (maximised) of the predicted states x_1..x_N (N, 4) under parameters p."""
    pos = np.asarray(X, float)[:, :2]
    r = spec.radius
    if spec.density_slots:
        dens = _slot_density_numpy(p[lay.p_dens], pos) / spec.h_max
    else:
        dens = spec.mixture.pdf(pos) / spec.h_max
    past_xy, past_w = decode_past(spec, lay, p)
    J = 0.0
    n = spec.horizon
    if spec.others:
        oq = np.asarray(p[lay.p_oth_xy], float).reshape(spec.others * n, 2)
        oc = np.repeat(np.asarray(p[lay.p_oth_c], float), n)
    for j, (first, count) in enumerate(spec.slot_offsets):
        q, wq = past_xy[first : first + count], past_w[first : first + count]
        ob = float(np.sum(wq * (penalty_numpy(pos[j], q, r, spec.gamma) + 1.0)))
        if spec.others:
            d2o = np.sum((pos[j] - oq) ** 2, axis=1)
            ob += float(np.sum(np.exp(oc - spec.gamma / (r * r) * d2o)))
        oh = float(np.sum(penalty_numpy(pos[j], pos[:j], r, spec.gamma) + 1.0))
        if spec.extended:
            z = 1.0 - spec.lam * (ob + oh)
            J += float(dens[j] * 0.5 * (z + np.sqrt(z * z + SOFT_FLOOR_EPS**2)))
        else:
            J += float(dens[j]) - spec.lam * ((ob - float(np.sum(wq))) + (oh - j))
    if spec.extended:
        wts = np.asarray(spec.field_weights, float)
        bxy, ba = decode_bumps(spec, lay, p)
        d2 = np.sum((pos[:, None, :] - bxy[None, :, :]) ** 2, axis=-1)  # (N, nb)
        fj = np.exp(-d2 / (2.0 * spec.bump_sigma**2)) @ ba
        J += float(p[lay.p_term_w][0] * np.sum(wts * fj))
        axy = p[lay.p_att_xy]
        d2a = np.sum((pos - axy) ** 2, axis=1)
        rho = np.sqrt(1.0 + d2a / spec.attractor_scale**2) - 1.0
        J -= float(p[lay.p_att_w][0] * np.sum(wts * rho))
        ref = np.asarray(p[lay.p_ref_xy], float).reshape(n, 2)
        d2r = np.sum((pos - ref) ** 2, axis=1)
        J -= float(p[lay.p_ref_w][0] * np.mean(np.sqrt(1.0 + d2r / r**2) - 1.0))
    return J
