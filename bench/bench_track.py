"""Search-and-track bench (issue 6 item 6): success over seeds and per-step cost.

    /work/venv/bin/python bench/bench_track.py                 # the full table (slow)
    /work/venv/bin/python bench/bench_track.py --seeds 5 --duration 15 --scaling 50,200
    /work/venv/bin/python bench/bench_track.py --search         # issue 19 search table

Table 1, per thesis example and seed: did the UAV find the target, did it then keep it in
view on ≥ 95 % of the steps, the fraction of steps whose 95 % region held the truth, and
the medians of the filter and MPC times (the filter's also over the search phase, where the
belief is largest). Goals (printed next to the measured values): found and kept in ≥ 18 of
20 seeds, truth in region ≥ 90 %, filter median ≤ 30 ms and MPC median ≤ 40 ms with up to
200 components.

Table 2: the search's detection statistics over 20000 target paths (the search path is the
same for every seed until the first detection), against a drifting-spiral search pattern:
from the mission's true initial state, and from initial states drawn from the prior (what
the planner's belief says; no search can be lucky with one truth there).

``--search`` (issue 19, item 2): P(found by 5 / 10 / T s) over ``--detection-draws``
prior-drawn target paths, the same paths for every search: the MPC's own search, the route
search (``target.search.planner: route``), the drifting spiral (drawn, and flown within
a_max), the particle look-ahead (flown within a_max, and not), the best route-family
candidate scored on these paths, a flyable path optimised on them (cross-entropy,
``--cem-iterations``) and the oracle that knows each path.

``--flown`` (issue 19, item 4): each seed flown on the double integrator and on the
quadrotor (calm air, no GPS error), the in-view fractions' medians, then over the seeds
both found the paired per-seed differences, and where the lost steps are (within 2 s of
the detection, later, lost for good). ``--common-paths``: the measurement noise on its own
stream, so both plants chase the same target path on a seed (by default each detection's
draw moves it); ``--quad-variant KEY=V+KEY=V``: another quadrotor run per seed with those
target.mpc overrides (``lead=S``: its feed-forward lead), e.g. ``inner_loop_lag=0.15``.

Table 3: how the filter and MPC times grow with max_components (50, 100, 200, 400) on a
search of example 2 that never finds the target, with the mission's threshold and with
λ = 0 (the belief fills the limit), as medians, p95 and the ratio to the smallest setting
measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavmission.api.track import (  # noqa: E402
    TrackParts,
    target_settings,
    track_figures,
    track_loop,
    track_parts,
)
from uavmission.config.loader import load_mission  # noqa: E402

EXAMPLES = ("track-example-1.yaml", "track-example-2.yaml")


class Setup:
    """The numbers this bench reads off a run's components."""

    def __init__(self, parts: TrackParts) -> None:
        p = parts.problem
        self.parts = parts
        self.Ts, self.radius, self.max_speed = p.sample_time, p.radius, p.max_speed
        self.max_accel = p.max_accel
        self.start, self.prior = p.start, parts.prior
        self.noise, self.A = parts.filter.noise, parts.filter.A


def make_setup(mission, target, *, max_components=None, threshold=None) -> Setup:
    return Setup(track_parts(mission, target, max_components=max_components,
                             threshold=threshold))


def solve_ms(st) -> float:
    return 1000.0 * float(st.solve.solve_time_s)


def run_one(path: Path, seed: int, duration: float | None, max_components: int | None = None,
            objective: str | None = None, mpc: dict | None = None,
            search_planner: str | None = None, common_paths: bool = False) -> dict:
    mission = load_mission(path).mission
    target = target_settings(mission)
    if search_planner is not None:
        target = target.model_copy(update={"search": target.search.model_copy(
            update={"planner": search_planner})})
    update = dict(mpc or {})
    if objective is not None:
        update["objective"] = objective
    if update:
        target = _with_mpc(target, update)
    setup = make_setup(mission, target, max_components=max_components)
    duration = float(mission.planner.duration) if duration is None else duration
    steps = track_loop(setup.parts, int(round(duration / setup.Ts)), seed,
                       common_paths=common_paths)
    fig = track_figures(steps, setup.radius)
    # Search phase (before the first detection): the belief is at its largest there.
    search = [st for st in steps[: next((i for i, st in enumerate(steps) if st.target.detected),
                                       len(steps))]]
    fig["search_filter_ms"] = float(np.median([st.target.filter_ms for st in search])) if search \
        else float("nan")
    fig["search_mpc_ms"] = float(np.median([solve_ms(st) for st in search])) if search \
        else float("nan")
    fig["found"] = fig["first_detection_s"] is not None
    fig["du_rms_tracking"] = du_rms_tracking(steps)
    fig["lost"] = lost_steps(steps)
    fig["kept"] = fig["found"] and fig["in_view_fraction"] >= 0.95
    # Could anyone have kept this target? The oracle pursuer on this seed's true path.
    fig["keepable"] = fig["found"] and bool(oracle_pursuit(
        np.array([st.target.truth[:2] for st in steps[len(search):]])[None], setup.radius,
        setup.max_speed, setup.Ts)[0] >= 0.95)
    return fig


def lost_steps(steps, early_s: float = 2.0) -> dict:
    """Where the steps out of view after the first detection are: within ``early_s`` of
    it (the braking after a detection at speed), later but seen again, and after the
    last detection (lost for good: the target outran the UAV or left the footprint for
    the rest of the run); zeros if never detected."""
    seen = [st.target.detected for st in steps]
    det = [i for i, v in enumerate(seen) if v]
    if not det:
        return {"early": 0, "later": 0, "final": 0, "after": 0}
    f, last = det[0], det[-1]
    ts = float(steps[1].t - steps[0].t) if len(steps) > 1 else 0.1
    k = f + int(round(early_s / ts))
    early = sum(not v for v in seen[f:min(k, last + 1)])
    later = sum(not v for v in seen[k:last + 1])
    return {"early": early, "later": later, "final": len(seen) - 1 - last,
            "after": len(seen) - f}


def du_rms_tracking(steps) -> float:
    """RMS of ‖u_k − u_{k−1}‖ (m/s²) per sample while tracking: from the first detection on
    (NaN if never detected). The commanded acceleration (the double integrator's) or the
    realised one (flown)."""
    det = [i for i, st in enumerate(steps) if st.target.detected]
    if not det:
        return float("nan")
    u = np.array([st.accel for st in steps[det[0]:]], float)
    if len(u) < 2:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(np.diff(u, axis=0) ** 2, axis=1))))


def smoothness_variant(item: str) -> tuple[str, dict]:
    """A ``--smoothness`` item: a number is ρ_Δ (``control_change_weight``); otherwise
    ``key=value+key=value`` target.mpc overrides (a gate as ``smoothing_gate=0.8/0.95``)."""
    try:
        return f"{float(item):g}", {"control_change_weight": float(item)}
    except ValueError:
        pass
    out: dict = {}
    for kv in item.split("+"):
        key, value = kv.split("=", 1)
        out[key] = [float(v) for v in value.split("/")] if "/" in value else float(value)
    return item, out


def smoothness_table(examples: list[str], seeds: list[int], weights: list[str],
                     duration: float | None, overrides: dict) -> None:
    """Issue 19 item 3: Δu RMS while tracking and the in-view fraction, per control-change
    weight ρ_Δ or in-view smoothing variant (:func:`smoothness_variant`), on the same seeds
    in the same run (the first is the reference)."""
    print(f"\n# Smooth tracking: RMS of Δu per sample while tracking and in-view fraction, "
          f"{len(seeds)} seeds per example, ρ_Δ = {weights}, other overrides "
          f"{overrides or 'none'}\n")
    print("| example | ρ_Δ | found | Δu RMS while tracking (median over found seeds) | "
          "ratio to the first ρ_Δ | in view (median) | kept in view ≥ 95 % |")
    print("|---|---|---|---|---|---|---|")
    for name in examples:
        base = None
        for item in weights:
            wgt, variant = smoothness_variant(item)
            rows = []
            for s in seeds:
                rows.append(run_one(ROOT / "missions" / name, s, duration,
                                    mpc={**overrides, **variant}))
                r = rows[-1]
                print(f"<!-- {name} ρ_Δ {wgt} seed {s}: first {r['first_detection_s']} "
                      f"in view {r['in_view_fraction']} Δu RMS {r['du_rms_tracking']:.3f} -->",
                      flush=True)
            found = [r for r in rows if r["found"]]
            du = float(np.median([r["du_rms_tracking"] for r in found])) if found \
                else float("nan")
            inview = float(np.median([r["in_view_fraction"] for r in found])) if found \
                else float("nan")
            base = du if base is None else base
            print(f"| {name} | {wgt} | {len(found)}/{len(rows)} | {du:.3f} | "
                  f"{du / base:.2f} | {inview:.3f} | {sum(r['kept'] for r in rows)} |",
                  flush=True)


def flown_in_view(path: Path, seed: int, duration: float | None, plant: str = "quadrotor",
                  mpc: dict | None = None, common_paths: bool = False,
                  simulation: dict | None = None) -> dict:
    """One search-and-track run flown on ``plant`` in calm air without GPS error
    (``mpc``: target.mpc overrides; ``simulation``: Simulation fields, e.g.
    ``{"feed_forward": {"lead": 0.15}}``; ``common_paths``: the measurement noise on its
    own stream, the target's path then the seed's alone)."""
    from uavmission.api.track import _flight_parts, tracking_loop
    from uavmission.config.simulation import Simulation
    from uavmission.runner.sinks import RecordList

    loaded = load_mission(path)
    mission = loaded.mission
    parts = track_parts(mission, _with_mpc(target_settings(mission), mpc), duration=duration)
    sim = Simulation.model_validate({**(simulation or {}), "plant": plant, "seed": seed})
    parts, flight = _flight_parts(loaded, parts, sim)
    rows = RecordList()
    outcome = tracking_loop(parts, seed, [rows], flight=flight,
                            common_paths=common_paths).run()
    if outcome.failure is not None:
        raise outcome.failure
    fig = track_figures(rows.records[:-1], parts.problem.radius)
    fig["found"] = fig["first_detection_s"] is not None
    fig["du_rms_tracking"] = du_rms_tracking(rows.records[:-1])
    fig["lost"] = lost_steps(rows.records[:-1])
    return fig


def quad_variant(item: str) -> tuple[str, dict, dict | None]:
    """A ``--quad-variant`` item ``key=value+key=value``: target.mpc overrides of the
    quadrotor's runs, ``lead=`` the quadrotor's simulation.feed_forward.lead (s)."""
    mpc: dict = {}
    sim: dict | None = None
    for kv in item.split("+"):
        key, value = kv.split("=", 1)
        if key == "lead":
            sim = {"feed_forward": {"lead": float(value)}}
        else:
            mpc.update(smoothness_variant(kv)[1])
    return item, mpc, sim


def flown_table(examples: list[str], seeds: list[int], duration: float | None,
                overrides: dict | None = None, *, common_paths: bool = False,
                quad_overrides: dict | None = None, simulation: dict | None = None,
                variants: list[tuple[str, dict, dict | None]] | None = None) -> None:
    """Issue 19 item 4: in-view fraction on the quadrotor in calm air against the double
    integrator (the planning model), same seeds, same run (``overrides``: target.mpc of
    both; ``quad_overrides``: target.mpc of the quadrotor's runs only; ``simulation``:
    the quadrotor's Simulation fields; ``common_paths``: both chase the same target path
    per seed; ``variants``: further quadrotor runs per seed, (label, target.mpc
    overrides, Simulation fields), each a row of its own), then the paired per-seed
    differences over the seeds both found."""
    print(f"\n# Flown: in-view fraction, double integrator vs quadrotor (calm, no GPS "
          f"error), {len(seeds)} seeds per example, overrides {overrides or 'none'}, "
          f"quadrotor-only overrides {quad_overrides or 'none'}, simulation "
          f"{simulation or 'default'}, target paths "
          f"{'common to both plants' if common_paths else 'the default stream'}\n")
    quads = [("quad", quad_overrides or {}, simulation), *(variants or [])]
    print("| example | found DI / quad | in view DI (median) | in view quad (median) | "
          "difference (goal ≤ 0.02) |" + (" quadrotor |" if variants else ""))
    print("|---|---|---|---|---|" + ("---|" if variants else ""))
    paired: list[tuple[str, str, list[tuple[int, float, float]]]] = []
    lost_rows: list[tuple[str, str, list[dict]]] = []
    for name in examples:
        di: list[dict] = []
        qd: list[list[dict]] = [[] for _ in quads]
        for s in seeds:
            di.append(run_one(ROOT / "missions" / name, s, duration, mpc=overrides,
                              common_paths=common_paths))
            for runs, (_, q_mpc, q_sim) in zip(qd, quads, strict=True):
                runs.append(flown_in_view(ROOT / "missions" / name, s, duration,
                                          mpc={**(overrides or {}), **q_mpc},
                                          common_paths=common_paths, simulation=q_sim))
            print(f"<!-- {name} seed {s}: DI first {di[-1]['first_detection_s']} in view "
                  f"{di[-1]['in_view_fraction']} lost {di[-1]['lost']}; " + "; ".join(
                      f"{label} first {runs[-1]['first_detection_s']} in view "
                      f"{runs[-1]['in_view_fraction']} lost {runs[-1]['lost']}"
                      for runs, (label, _, _) in zip(qd, quads, strict=True)) + " -->",
                  flush=True)
        a = [r["in_view_fraction"] for r in di if r["found"]]
        ma = float(np.median(a)) if a else float("nan")
        lost_rows.append((name, "DI", [r["lost"] for r in di if r["found"]]))
        for runs, (label, _, _) in zip(qd, quads, strict=True):
            b = [r["in_view_fraction"] for r in runs if r["found"]]
            mb = float(np.median(b)) if b else float("nan")
            print(f"| {name} | {len(a)} / {len(b)} of {len(seeds)} | {ma:.3f} | {mb:.3f} | "
                  f"{abs(ma - mb):.3f} |" + (f" {label} |" if variants else ""), flush=True)
            lost_rows.append((name, label, [r["lost"] for r in runs if r["found"]]))
            paired.append((name, label, [
                (s, x["in_view_fraction"], y["in_view_fraction"])
                for s, x, y in zip(seeds, di, runs, strict=True) if x["found"] and y["found"]]))
    print("\n# Paired: seeds found by both plants, in-view DI − quadrotor per seed\n")
    print("| example | quadrotor | seeds found by both | in view DI (median / mean) | "
          "in view quad (median / mean) | DI − quad (median) | DI − quad (mean) | "
          "worst seed (DI − quad) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, label, rows in paired:
        if not rows:
            print(f"| {name} | {label} | 0 | — | — | — | — | — |", flush=True)
            continue
        d = np.array([x - y for _, x, y in rows])
        xa, ya = [x for _, x, _ in rows], [y for _, _, y in rows]
        w = int(np.argmax(d))
        print(f"| {name} | {label} | {len(rows)} ({', '.join(str(s) for s, _, _ in rows)}) | "
              f"{np.median(xa):.3f} / {np.mean(xa):.3f} | "
              f"{np.median(ya):.3f} / {np.mean(ya):.3f} | {np.median(d):.3f} | "
              f"{np.mean(d):.3f} | seed {rows[w][0]}: {d[w]:.3f} |", flush=True)
    print("\n# Where the lost steps are (seeds each plant found): out of view within 2 s of "
          "the first detection, later but seen again, after the last detection (lost for "
          "good); summed over the seeds, as a share of all the steps after the detections\n")
    print("| example | plant | seeds | steps after detection | lost ≤ 2 s after it, seen again | "
          "lost later, seen again | lost for good (seeds) |")
    print("|---|---|---|---|---|---|---|")
    for name, label, ls in lost_rows:
        n = sum(x["after"] for x in ls) or 1
        e, lt, fn = (sum(x[k] for x in ls) for k in ("early", "later", "final"))
        print(f"| {name} | {label} | {len(ls)} | {n} | {e} ({e / n:.3f}) | "
              f"{lt} ({lt / n:.3f}) | {fn} ({fn / n:.3f}; "
              f"{sum(x['final'] > 0 for x in ls)}) |", flush=True)


def turning_table(seeds: list[int], duration: float | None) -> None:
    """Issue 19 item 5: the turning-target mission's truth inside the 95 % region."""
    name = "track-turning.yaml"
    print(f"\n# Turning target ({name}, coordinated-turn filter, 3 s head start), "
          f"{len(seeds)} seeds\n")
    print("| seed | first detection s | in view | truth in 95 % region |")
    print("|---|---|---|---|")
    region = []
    for s in seeds:
        r = run_one(ROOT / "missions" / name, s, duration)
        region.append(r["truth_in_region_fraction"])
        print(f"| {s} | {r['first_detection_s']} | {r['in_view_fraction']} | "
              f"{region[-1]:.3f} |", flush=True)
    print(f"| all | | | mean {np.mean(region):.3f}, min {np.min(region):.3f} "
          "(goal ≥ 0.90) |")


def oracle_pursuit(paths: np.ndarray, radius: float, max_speed: float, Ts: float
                   ) -> np.ndarray:
    """In-view fraction (P,) of an oracle pursuer on target paths (P, K, 2): it starts on
    the target and at each sample moves straight toward the target's true next position by
    up to v_max·Ts (it knows the truth and ignores a_max). What it loses, a target faster
    than the UAV took out of view; no planner on a belief does better on those steps."""
    q = paths[:, 0].copy()
    seen = np.ones(paths.shape[:2], bool)
    for k in range(1, paths.shape[1]):
        d = paths[:, k] - q
        nd = np.linalg.norm(d, axis=1, keepdims=True)
        q = q + d * np.minimum(1.0, max_speed * Ts / np.maximum(nd, 1e-12))
        seen[:, k] = np.linalg.norm(paths[:, k] - q, axis=1) < radius
    return seen.mean(axis=1)


def keepable_fraction(setup: Setup, target, detect_s: float, duration: float,
                      draws: int, seed: int = 0) -> float:
    """P(the oracle pursuer keeps the target in view on ≥ 95 % of the steps after a
    detection at ``detect_s``), over ``draws`` target paths from the mission's truth."""
    rng = np.random.default_rng(seed)
    x = np.repeat(np.asarray(target.truth.state, float)[None], draws, 0)
    advance = target_step(setup)
    k0, steps = int(round(detect_s / setup.Ts)), int(round(duration / setup.Ts))
    paths = np.empty((draws, steps - k0, 2))
    for k in range(steps):
        if k >= k0:
            paths[:, k - k0] = x[:, :2]
        x = advance(x, rng)
    return float(np.mean(oracle_pursuit(paths, setup.radius, setup.max_speed, setup.Ts)
                         >= 0.95))


def _with_mpc(target, mpc: dict | None):
    if not mpc:
        return target
    return target.model_copy(update={"mpc": target.mpc.model_validate(
        {**target.mpc.model_dump(), **mpc})})


def hidden(target):
    """The target section with the truth out of reach: the UAV never detects it."""
    return target.model_copy(update={"truth": target.truth.model_copy(
        update={"state": (1e6, 1e6, 0.0, 0.0), "sample": False})})


def search_path(mission, target, duration: float, seed: int = 0) -> tuple[Setup, np.ndarray]:
    """The MPC's search path (UAV positions (K, 2)) while the target has not been seen.

    Until the first detection every filter update is a not-seen update, which does not
    depend on the target, so this path is the same for every seed: fly it once with the
    target out of reach.
    """
    setup = make_setup(mission, hidden(target))
    steps = int(round(duration / setup.Ts))
    return setup, np.array([st.state[:2] for st in track_loop(setup.parts, steps, seed,
                                                               timing=False)])


def drifting_spiral_path(setup: Setup, duration: float, spacing: float) -> np.ndarray:
    """A classic search pattern for comparison: fly to the prior's mean at v_max, then an
    Archimedean spiral with ``spacing`` between turns around the mean drifting with the
    prior's mean velocity (a moving datum), at v_max along the spiral relative to the
    datum. It ignores a_max (its first turns are tighter than the UAV can fly), so it is an
    optimistic baseline."""
    Ts, vmax = setup.Ts, setup.max_speed
    m0, vbar = setup.prior.mean()[:2], setup.prior.mean()[2:]
    steps = int(round(duration / Ts))
    pos, t, out = setup.start[:2].copy(), 0.0, []
    while len(out) < steps:
        d = m0 + vbar * t - pos
        if np.linalg.norm(d) < vmax * Ts:
            break
        out.append(pos.copy())
        pos = pos + vmax * Ts * d / np.linalg.norm(d)
        t += Ts
    b, theta = spacing / (2.0 * np.pi), 0.0
    rel_speed = max(vmax - float(np.linalg.norm(vbar)), 0.1 * vmax)
    while len(out) < steps:
        out.append(pos.copy())
        theta += rel_speed * Ts / max(b * theta, 0.5 * spacing)
        t += Ts
        pos = m0 + vbar * t + b * theta * np.array([np.cos(theta), np.sin(theta)])
    return np.array(out)


def particle_lookahead_path(setup: Setup, duration: float, particles: int = 3000,
                            segment: float = 1.0, segments: int = 3,
                            turns: tuple[float, ...] = (0.0, 0.5236, -0.5236, 1.0472,
                                                        -1.0472, 1.5708, -1.5708),
                            seed: int = 1, flyable: bool = False) -> np.ndarray:
    """A particle look-ahead planner for comparison (bench only): bootstrap ``particles``
    from the prior, every ``segment`` seconds score the 7³ = 343 paths of ``segments``
    straight legs at v_max (each leg's heading the previous one's turned by one of
    ``turns`` rad; the first from the current heading, toward the prior's mean at the
    start) by the probability of first detection along them on the surviving particles
    (exact disc), fly the best one's first leg, drop the particles it saw (the exact
    not-seen update) and move the rest by the motion model. It ignores a_max, as the
    spiral does (an optimistic baseline), unless ``flyable``: then each candidate is the
    legs flown from the UAV's state within v_max and a_max by the route search's pursuit
    law (``search_route.pursue``). Its particles come from their own stream."""
    from uavmission.planners.search_route import (
        detection_probability,
        propagate,
        pursue,
        sample_belief,
    )

    rng = np.random.default_rng(seed)
    Ts, vmax, r = setup.Ts, setup.max_speed, setup.radius
    steps, seg = int(round(duration / Ts)), int(round(segment / Ts))
    x = sample_belief(setup.prior, particles, rng)
    pos = setup.start[:2].astype(float).copy()
    vel0 = np.asarray(setup.start[2:4], float).copy() if len(setup.start) >= 4 else np.zeros(2)
    d = setup.prior.mean()[:2] - pos
    heading = float(np.arctan2(d[1], d[0]))
    grid = np.array(np.meshgrid(*[turns] * segments, indexing="ij")).reshape(segments, -1).T
    out = []
    advance = target_step(setup)
    while len(out) < steps:
        head = heading + np.cumsum(grid, axis=1)  # (C, segments)
        vel = vmax * np.stack([np.cos(head), np.sin(head)], -1)  # (C, segments, 2)
        vel = np.repeat(vel, seg, axis=1)  # (C, segments·seg, 2)
        cand = pos + Ts * np.cumsum(vel, axis=1)
        if flyable:
            flown = pursue(np.concatenate([pos, vel0]), cand, Ts, vmax, setup.max_accel)
            cand = flown[:, :, :2]
        # the UAV at samples k+0..k+L−1 sees the particles of the same samples
        cand0 = np.concatenate([np.repeat(pos[None, None], len(cand), 0), cand[:, :-1]], 1)
        fut = np.concatenate([x[None, :, :2], propagate(x, setup.A, setup.noise,
                                                        cand0.shape[1] - 1, rng)], 0)
        best = int(np.argmax(detection_probability(cand0, fut, r)))
        for j in range(seg):
            if len(out) >= steps:
                break
            out.append(pos.copy())
            seen = np.hypot(*(x[:, :2] - pos).T) < r
            x = x[~seen] if (~seen).sum() > 10 else x
            x = advance(x, rng)
            pos = cand[best, j].copy()
            if flyable:
                vel0 = flown[best, j, 2:].copy()
        heading = float(head[best, 0])
    return np.array(out)


def target_step(setup: Setup):
    """x_{k+1} = A x_k + w_k (3.39) for a batch of target states (P, 4), w_k drawn from the
    process-noise mixture: a function (x, rng) -> next x."""
    nz = setup.noise
    beta = nz.weights / nz.weights.sum()
    Lq = np.linalg.cholesky(nz.covs + 1e-12 * np.eye(4))

    def advance(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        m = rng.choice(len(beta), size=len(x), p=beta)
        return x @ setup.A.T + nz.means[m] + np.einsum("nij,nj->ni", Lq[m],
                                                       rng.standard_normal((len(x), 4)))
    return advance


def detection_statistics(setup: Setup, target, uav: np.ndarray, draws: int,
                         seed: int = 0) -> dict:
    """P(first detection by t) of a fixed search path ``uav`` (K, 2), over ``draws`` target
    paths from the motion model (3.39) (initial state as the mission gives it, or drawn
    from the prior), each checked against the footprint (3.3) at every sample."""
    rng = np.random.default_rng(seed)
    if target.truth.state is not None:
        x = np.repeat(np.asarray(target.truth.state, float)[None], draws, 0)
    else:
        pr = setup.prior
        comp = rng.choice(pr.n_components, size=draws, p=pr.weights / pr.weights.sum())
        L = np.linalg.cholesky(pr.covs)
        x = pr.means[comp] + np.einsum("nij,nj->ni", L[comp], rng.standard_normal((draws, 4)))
    advance = target_step(setup)
    first = np.full(draws, np.inf)
    for k in range(len(uav)):
        seen = np.hypot(*(x[:, :2] - uav[k]).T) < setup.radius
        first[seen & ~np.isfinite(first)] = k * setup.Ts
        x = advance(x, rng)
    T = len(uav) * setup.Ts
    found = np.isfinite(first)
    return {"p_found": float(found.mean()), "draws": draws,
            "t_median": float(np.median(first[found])) if found.any() else float("nan"),
            "p_by": {t: float(np.mean(first <= t)) for t in (5.0, 10.0, T)}}


def search_detection_probability(path: Path, duration: float, draws: int = 20000,
                                 mpc: dict | None = None, seed: int = 0) -> dict:
    """P(first detection by t) of the planner's search over ``draws`` target paths: the
    exact detection statistics of this search, not the ±2-seed noise of 20 closed-loop
    runs, keyed "MPC" and "spiral" (the drifting spiral, for comparison), each with the
    same statistics for prior-drawn initial states under "prior"."""
    mission = load_mission(path).mission
    target = _with_mpc(target_settings(mission), mpc)
    setup, uav = search_path(mission, target, duration, seed)
    spiral = drifting_spiral_path(setup, duration, 2.0 * setup.radius)
    # The same paths against targets whose initial state is drawn from the prior: what the
    # belief itself says, so no search can be lucky with one truth here.
    prior = target.model_copy(update={"truth": target.truth.model_copy(
        update={"state": None, "sample": True})})
    out = {}
    for label, path in (("MPC", uav), ("spiral", spiral)):
        out[label] = detection_statistics(setup, target, path, draws, seed)
        out[label]["prior"] = detection_statistics(setup, prior, path, draws, seed)
    return out


def prior_drawn_paths(setup: Setup, draws: int, steps: int, seed: int = 0) -> np.ndarray:
    """``draws`` target position paths (steps, draws, 2) from the motion model (3.39),
    initial states drawn from the prior (the same stream as :func:`detection_statistics`
    with a prior-drawn truth, so the figures agree draw for draw)."""
    rng = np.random.default_rng(seed)
    pr = setup.prior
    comp = rng.choice(pr.n_components, size=draws, p=pr.weights / pr.weights.sum())
    L = np.linalg.cholesky(pr.covs)
    x = pr.means[comp] + np.einsum("nij,nj->ni", L[comp], rng.standard_normal((draws, 4)))
    advance = target_step(setup)
    out = np.empty((steps, draws, 2))
    for k in range(steps):
        out[k] = x[:, :2]
        x = advance(x, rng)
    return out


def first_detection(paths: np.ndarray, uav: np.ndarray, radius: float) -> np.ndarray:
    """Sample index of the first detection (draws,) of a search path ``uav`` (K, 2)
    against target paths (K, draws, 2); a huge number where never seen."""
    K = min(len(uav), len(paths))
    seen = np.zeros((K, paths.shape[1]), bool)
    for k in range(K):
        seen[k] = np.hypot(*(paths[k] - uav[k]).T) < radius
    return np.where(seen.any(0), seen.argmax(0), 10 ** 9)


def oracle_intercept(paths: np.ndarray, start: np.ndarray, max_speed: float, radius: float
                     ) -> np.ndarray:
    """First sample at which a UAV that knows the target's whole path could be on it:
    ‖x_k − start‖ ≤ v_max·k·Ts + r (flying straight at v_max, no a_max) — the bound no
    search can beat. Ts is folded into ``max_speed`` (metres per sample)."""
    k = np.arange(len(paths))[:, None]
    reach = np.hypot(*(paths - start[:2]).transpose(2, 0, 1)) <= max_speed * k + radius
    return np.where(reach.any(0), reach.argmax(0), 10 ** 9)


def fly_knots(state: np.ndarray, knots: np.ndarray, per_knot: int, Ts: float, vmax: float,
              amax: float) -> np.ndarray:
    """Positions (R, K, 2) at samples 1..K of the double integrator (3.40) flying R
    piecewise-constant acceleration sequences (R, n, 2) (``per_knot`` samples each),
    clipped to a_max and to v_max."""
    U = np.repeat(np.asarray(knots, float), per_knot, axis=1)
    U = U * np.minimum(1.0, amax / np.maximum(np.linalg.norm(U, axis=2, keepdims=True),
                                              1e-12))
    R, K = U.shape[:2]
    x = np.repeat(np.asarray(state, float)[None, :2], R, 0)
    v = np.repeat(np.asarray(state, float)[None, 2:4], R, 0)
    out = np.empty((R, K, 2))
    for k in range(K):
        vn = v + Ts * U[:, k]
        vn = vn * np.minimum(1.0, vmax / np.maximum(np.linalg.norm(vn, axis=1,
                                                                    keepdims=True), 1e-12))
        x = x + 0.5 * Ts * (v + vn)
        v = vn
        out[:, k] = x
    return out


def optimised_flyable_path(setup: Setup, paths: np.ndarray, init: np.ndarray,
                           iterations: int, population: int = 200, per_knot: int = 5,
                           seed: int = 3) -> np.ndarray:
    """An upper-bound estimate for flyable open-loop searches: the cross-entropy method over
    accelerations held for ``per_knot`` samples, started from ``init`` (K, 4) flown states,
    scored *on the very target paths it is measured on* (in-sample, so optimistic); the
    UAV path (K, 2) at samples 0..K−1."""
    from uavmission.planners.search_route import detection_probability

    rng = np.random.default_rng(seed)
    Ts, K = setup.Ts, len(init)
    x0 = np.concatenate([setup.start[:2], setup.start[2:4] if len(setup.start) >= 4
                         else np.zeros(2)])
    v = np.vstack([x0[None, 2:], init[:, 2:]])
    n = (K - 1) // per_knot
    mu = (np.diff(v, axis=0) / Ts)[: n * per_knot].reshape(n, per_knot, 2).mean(1)
    sig = np.full_like(mu, 1.5)
    target = paths[1: n * per_knot + 1]  # UAV at samples 1.. against the same samples
    best, best_knots = -1.0, mu
    for _ in range(int(iterations)):
        Z = mu[None] + sig[None] * rng.standard_normal((population, n, 2))
        Z[0] = best_knots
        score = detection_probability(fly_knots(x0, Z, per_knot, Ts, setup.max_speed,
                                                setup.max_accel), target, setup.radius)
        elite = np.argsort(-score)[: max(2, population // 10)]
        if score[elite[0]] > best:
            best, best_knots = float(score[elite[0]]), Z[elite[0]].copy()
        mu = 0.3 * mu + 0.7 * Z[elite].mean(0)
        sig = 0.3 * sig + 0.7 * Z[elite].std(0) + 0.05
    flown = fly_knots(x0, best_knots[None], per_knot, Ts, setup.max_speed,
                      setup.max_accel)[0]
    return np.vstack([x0[None, :2], flown])[:K]


def search_table(examples: list[str], draws: int, duration: float | None,
                 overrides: dict, cem_iterations: int = 40) -> None:
    """Issue 19 item 2: P(found by 5 / 10 / T s) of each search on ``draws`` prior-drawn
    target paths, every search against the same paths, in one run: the MPC's own search
    (the default), the route search, the drifting spiral, the particle look-ahead flown
    within a_max and without it, and two bounds — the best of the route search's first
    candidates scored on these very paths (in-sample: the best this route family can do)
    and the oracle that knows each target's path."""
    from uavmission.planners.search_route import (
        RoutePlanner,
        RouteSettings,
        detection_probability,
        pursue,
    )

    print(f"\n# Search, issue 19 second pass: P(found by t) over {draws} prior-drawn target "
          "paths, the same paths for every search\n")
    print("| example | search | flyable (a_max) | P(found by 5 s) | P(found by 10 s) | "
          "P(found by T) | median first detection s | planning s (wall) |")
    print("|---|---|---|---|---|---|---|---|")
    for name in examples:
        mission = load_mission(ROOT / "missions" / name).mission
        T = float(mission.planner.duration) if duration is None else duration
        target = _with_mpc(target_settings(mission), overrides)
        route_t = target.model_copy(update={"search": target.search.model_copy(
            update={"planner": "route"})})
        mpc_t = target.model_copy(update={"search": target.search.model_copy(
            update={"planner": "mpc"})})
        setup = make_setup(mission, mpc_t)
        K = int(round(T / setup.Ts))
        paths = prior_drawn_paths(setup, draws, K)
        rows: list[tuple[str, str, np.ndarray, float]] = []
        for label, tg in (("MPC (target.search.planner: mpc)", mpc_t),
                          ("route search (target.search.planner: route)", route_t)):
            t0 = time.perf_counter()
            _, uav = search_path(mission, tg, T)
            rows.append((label, "yes (flown by the MPC)", first_detection(paths, uav,
                         setup.radius), time.perf_counter() - t0))
        t0 = time.perf_counter()
        uav = drifting_spiral_path(setup, T, 2.0 * setup.radius)
        rows.append(("drifting spiral, 2r lanes", "no", first_detection(paths, uav,
                     setup.radius), time.perf_counter() - t0))
        x0 = np.concatenate([setup.start[:2], setup.start[2:4] if len(setup.start) >= 4
                             else np.zeros(2)])
        flown_spiral = pursue(x0, uav[1:], setup.Ts, setup.max_speed, setup.max_accel)
        rows.append(("drifting spiral, 2r lanes, flown within a_max (pursuit)", "yes",
                     first_detection(paths, np.vstack([x0[None, :2], flown_spiral[:, :2]]),
                                     setup.radius), 0.0))
        for fly in (True, False):
            t0 = time.perf_counter()
            uav = particle_lookahead_path(setup, T, flyable=fly)
            rows.append(("particle look-ahead (3000 particles, 343 three-second paths)",
                         "yes (pursuit)" if fly else "no",
                         first_detection(paths, uav, setup.radius),
                         time.perf_counter() - t0))
        # In-sample bound of the route family: its first plan's candidates, flown from the
        # start to T, each scored on these same paths; the best one.
        t0 = time.perf_counter()
        s = route_t.search
        rp = RoutePlanner(RouteSettings(lookahead=T, particles=s.particles,
                                        spacings=s.spacings, radii=s.radii, angles=s.angles,
                                        datums=s.datums, seed=s.seed),
                          radius=setup.radius, max_speed=setup.max_speed,
                          max_accel=setup.max_accel, sample_time=setup.Ts,
                          target_matrix=setup.A, noise=setup.noise)
        _, flown = rp.candidates(x0, setup.prior, K)
        routes = np.concatenate([np.repeat(x0[None, None, :2], len(flown), 0),
                                 flown[:, :-1, :2]], 1)
        scores = detection_probability(routes, paths, setup.radius)
        top = int(np.argmax(scores))
        best_first = first_detection(paths, routes[top], setup.radius)
        rows.append((f"bound: best of the route family's {len(flown)} candidates scored on "
                     "these paths (in-sample)", "yes (pursuit)", best_first,
                     time.perf_counter() - t0))
        if cem_iterations:
            t0 = time.perf_counter()
            uav = optimised_flyable_path(setup, paths, flown[top], cem_iterations)
            rows.append((f"bound: a flyable path optimised on these paths (cross-entropy, "
                         f"{cem_iterations} × 200, in-sample)", "yes",
                         first_detection(paths, uav, setup.radius),
                         time.perf_counter() - t0))
        rows.append(("bound: oracle that knows the path (straight at v_max)", "no",
                     oracle_intercept(paths, x0, setup.max_speed * setup.Ts, setup.radius),
                     0.0))
        for label, fly, fd, wall in rows:
            t = fd * setup.Ts
            found = fd < K
            med = float(np.median(t[found])) if found.any() else float("nan")
            print(f"| {name} | {label} | {fly} | {np.mean(t <= 5.0 + 1e-9):.3f} | "
                  f"{np.mean(t <= 10.0 + 1e-9):.3f} | {np.mean(found):.3f} (T = {T:g} s) | "
                  f"{med:.1f} | {wall:.0f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1,
                    help="seeds first-seed .. first-seed + seeds − 1")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated s per run (default: the mission's duration)")
    ap.add_argument("--objective", choices=("auto", "density", "disc", "stagewise"), default=None,
                    help="override the missions' MPC objective")
    ap.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="override a target.mpc setting of the missions (repeatable)")
    ap.add_argument("--detection-draws", type=int, default=20000,
                    help="target paths for the search's P(found) table (0 = skip)")
    ap.add_argument("--scaling-duration", type=float, default=15.0)
    ap.add_argument("--scaling", default="50,100,200,400", help="max_components values")
    ap.add_argument("--examples", default=",".join(EXAMPLES))
    ap.add_argument("--smoothness", default=None, metavar="RHO|KEY=V+KEY=V,...",
                    help="only the smooth-tracking table for these control-change weights or "
                    "target.mpc override sets (the first is the reference)")
    ap.add_argument("--flown", action="store_true",
                    help="only the double integrator vs quadrotor (calm) in-view table")
    ap.add_argument("--common-paths", action="store_true",
                    help="--flown: the measurement noise on its own stream, so both plants "
                    "chase the same target path on a seed")
    ap.add_argument("--quad-mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="--flown: a target.mpc override of the quadrotor's runs only")
    ap.add_argument("--lead", type=float, default=None,
                    help="--flown: the quadrotor's simulation.feed_forward.lead (s)")
    ap.add_argument("--quad-variant", action="append", default=[], metavar="KEY=V+KEY=V",
                    help="--flown: another quadrotor run per seed with these target.mpc "
                    "overrides (lead=S: its feed-forward lead), a row of its own (repeatable)")
    ap.add_argument("--turning", action="store_true",
                    help="only the turning-target mission's region table")
    ap.add_argument("--search", action="store_true",
                    help="only the issue-19 search table (MPC, route search, baselines, "
                    "bounds) over --detection-draws prior-drawn paths")
    ap.add_argument("--search-planner", choices=("mpc", "route"), default=None,
                    help="override the missions' target.search.planner in the seed table")
    ap.add_argument("--cem-iterations", type=int, default=40,
                    help="iterations of the in-sample optimised flyable path of --search "
                    "(0 = skip that bound)")
    args = ap.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    overrides = dict(kv.split("=", 1) for kv in args.mpc)
    if args.search:
        search_table([e for e in args.examples.split(",") if e], args.detection_draws,
                     args.duration, overrides, args.cem_iterations)
        return
    if args.flown or args.turning:
        if args.flown:
            quad = dict(kv.split("=", 1) for kv in args.quad_mpc)
            flown_table([e for e in args.examples.split(",") if e], seeds, args.duration,
                        {k: smoothness_variant(f"{k}={v}")[1][k] for k, v in overrides.items()},
                        common_paths=args.common_paths,
                        quad_overrides={k: smoothness_variant(f"{k}={v}")[1][k]
                                        for k, v in quad.items()},
                        simulation=None if args.lead is None else
                        {"feed_forward": {"lead": args.lead}},
                        variants=[quad_variant(v) for v in args.quad_variant])
        if args.turning:
            turning_table(seeds, args.duration)
        return
    if args.smoothness is not None:
        smoothness_table([e for e in args.examples.split(",") if e], seeds,
                         [v for v in args.smoothness.split(",") if v], args.duration,
                         overrides)
        return

    span = "the mission's duration" if args.duration is None else f"{args.duration:g} s"
    if not seeds:
        args.examples = ""
    print(f"# Search and track, {len(seeds)} seeds × {span} per example, objective "
          f"{args.objective or 'as in the mission'}, overrides {overrides or 'none'}, "
          f"search {args.search_planner or 'as in the mission'}\n")
    print("| example | found | kept in view ≥95 % | found and keepable (oracle ≥ 95 %) "
          "| in view (median) | truth in 95 % region "
          "| filter ms (median) | filter ms while searching (median / worst seed) "
          "| MPC ms (median) | components (max) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in [e for e in args.examples.split(",") if e]:
        t0 = time.perf_counter()
        rows = []
        for s in seeds:  # one progress line per seed, so a cut-short run still reports
            rows.append(run_one(ROOT / "missions" / name, s, args.duration,
                                objective=args.objective, mpc=overrides,
                                search_planner=args.search_planner))
            r = rows[-1]
            print(f"<!-- {name} seed {s}: found {r['found']} kept {r['kept']} first "
                  f"{r['first_detection_s']} in view {r['in_view_fraction']} keepable "
                  f"{r['keepable']} region "
                  f"{r['truth_in_region_fraction']:.3f} filter {r['filter_time_ms']['median']:.1f} "
                  f"search filter {r['search_filter_ms']:.1f} MPC "
                  f"{r['solve_time_ms']['median']:.1f} -->", flush=True)
        n = len(rows)
        found = sum(r["found"] for r in rows)
        kept = sum(r["kept"] for r in rows)
        keepable = sum(r["keepable"] for r in rows)
        kept_k = sum(r["kept"] and r["keepable"] for r in rows)
        inview = [r["in_view_fraction"] for r in rows if r["found"]]
        region = float(np.mean([r["truth_in_region_fraction"] for r in rows]))
        f_med = float(np.median([r["filter_time_ms"]["median"] for r in rows]))
        m_med = float(np.median([r["solve_time_ms"]["median"] for r in rows]))
        cmax = max(r["components"]["max"] for r in rows)
        f_search = [r["search_filter_ms"] for r in rows if np.isfinite(r["search_filter_ms"])]
        fs = (f"{np.median(f_search):.1f} / {np.max(f_search):.1f}" if f_search else "—")
        print(f"| {name} | {found}/{n} | {kept}/{n} (goal ≥ {int(np.ceil(0.9 * n))}) | "
              f"{keepable}/{n} (kept {kept_k} of them) | "
              f"{np.median(inview) if inview else float('nan'):.3f} | {region:.3f} "
              f"(goal ≥ 0.90) | {f_med:.1f} (goal ≤ 30) | {fs} | {m_med:.1f} (goal ≤ 40) | "
              f"{cmax} |", flush=True)
        print(f"<!-- {name}: {time.perf_counter() - t0:.0f} s wall; first detection s: "
              f"{[r['first_detection_s'] for r in rows]} -->", flush=True)

    if args.detection_draws and seeds:
        print(f"\n# Search: P(found) of the search path over {args.detection_draws} target "
              "paths (exact statistics of the same planner; the seeds above sample it)\n")
        print("| example | search | P(found by 5 s) | P(found by 10 s) | P(found by T) | "
              "median first detection s | prior-drawn target: P(found by 5 s) | by T |")
        print("|---|---|---|---|---|---|---|---|")
        keep: dict[str, tuple[float, float]] = {}
        found_by: dict[str, float] = {}
        for name in [e for e in args.examples.split(",") if e]:
            mission = load_mission(ROOT / "missions" / name).mission
            T = float(mission.planner.duration) if args.duration is None else args.duration
            d = search_detection_probability(ROOT / "missions" / name, T,
                                             args.detection_draws, overrides)
            for label, key in (("MPC", "MPC"), ("drifting spiral, 2r lanes (no a_max)",
                                                "spiral")):
                r, q = d[key], d[key]["prior"]
                print(f"| {name} | {label} | {r['p_by'][5.0]:.3f} | {r['p_by'][10.0]:.3f} | "
                      f"{r['p_found']:.3f} (T = {T:g} s) | {r['t_median']:.1f} | "
                      f"{q['p_by'][5.0]:.3f} | {q['p_found']:.3f} |", flush=True)
            keep[name] = (d["MPC"]["t_median"], T)
            found_by[name] = d["MPC"]["p_found"]
        print(f"\n# Keeping: P(an oracle pursuer — knows the truth, starts on the target at "
              f"the search's median first detection, flies straight at it at v_max, no "
              f"a_max — holds it in view on ≥ 95 % of the remaining steps), over "
              f"{args.detection_draws} target paths; with P(found) it estimates the most seeds a "
              "planner can find and keep\n")
        print("| example | detection at s | P(keepable) | P(found by T) × P(keepable) | "
              "expected seeds of 20 |")
        print("|---|---|---|---|---|")
        for name, (td, T) in keep.items():
            mission = load_mission(ROOT / "missions" / name).mission
            target = _with_mpc(target_settings(mission), overrides)
            setup = make_setup(mission, target)
            pk = keepable_fraction(setup, target, td, T, args.detection_draws)
            pf = found_by[name]
            print(f"| {name} | {td:.1f} | {pk:.3f} | {pf * pk:.3f} | {20 * pf * pk:.1f} |",
                  flush=True)

    values = [int(v) for v in args.scaling.split(",") if v]
    if not values:
        return
    print(f"\n# Cost against max_components: the search of example 2 with the target out of "
          f"reach ({args.scaling_duration:g} s, all of it searching; deterministic), with the "
          "mission's threshold λ = 0.001 and with λ = 0 (only the limit: the belief fills "
          "it)\n")
    print("| max_components | λ | components (median / max) | filter ms (median) | ratio "
          "| filter ms (p95) | MPC ms (median) | ratio | MPC ms (p95) |")
    print("|---|---|---|---|---|---|---|---|---|")
    mission = load_mission(ROOT / "missions" / EXAMPLES[1]).mission
    target = _with_mpc(target_settings(mission), overrides)
    for lam in (None, 0.0):
        base_f = base_m = None
        for mc in values:
            c = search_cost(mission, target, args.scaling_duration, mc, lam)
            base_f = base_f or c["filter"][0]
            base_m = base_m or c["mpc"][0]
            lam_s = f"{target.reduction.threshold:g}" if lam is None else f"{lam:g}"
            print(f"| {mc} | {lam_s} | {c['components'][0]:.0f} / {c['components'][1]} | "
                  f"{c['filter'][0]:.1f} | {c['filter'][0] / base_f:.2f} | "
                  f"{c['filter'][1]:.1f} | {c['mpc'][0]:.1f} | {c['mpc'][0] / base_m:.2f} | "
                  f"{c['mpc'][1]:.1f} |", flush=True)


def search_cost(mission, target, duration: float, max_components: int,
                threshold: float | None) -> dict:
    """Per-step filter and MPC time of a search that never finds the target (the belief at
    its largest the whole run): medians and p95, and the belief's size."""
    setup = make_setup(mission, hidden(target), max_components=max_components,
                       threshold=threshold)
    steps = track_loop(setup.parts, int(round(duration / setup.Ts)), 0)
    f = [st.target.filter_ms for st in steps]
    m = [solve_ms(st) for st in steps]
    comps = [st.target.belief.n_components for st in steps]
    return {"filter": (float(np.median(f)), float(np.percentile(f, 95))),
            "mpc": (float(np.median(m)), float(np.percentile(m, 95))),
            "components": (float(np.median(comps)), int(max(comps)))}


if __name__ == "__main__":
    main()
