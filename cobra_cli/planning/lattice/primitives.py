"""The primitive table: what each gait does over one cycle and half a cycle, and what a gait change costs.

A primitive takes the CoM frame (CoM x, y and the ROM heading of eq. 4) from a start pose to an end pose;
``delta`` = (dx, dy, dpsi) is the end pose in the start pose's frame, ``footprint`` the swept footprint
(footprint.py) in that frame, ``duration`` its time. Kinds:

- "cycle": one cycle of a gait from its steady state (the cycle starting at CPG phase 0, after
  ``warmup_cycles`` cycles from a settled CPG state, as robot/gaits.py measure_gait does);
- "half": half a cycle. The two halves of a cycle differ (sidewind-left: 0.20 and 0.30 m), so the
  half primitive is their mean (two halves compose to about one cycle) and its footprint the union of
  both halves' sweeps, so that it holds from either phase;
- "switch": gait A -> gait B: in place for the rate-limited ramp of robot/cpg.py CPGSchedule.then plus
  ``switch_settle_s`` for the CPG to follow, then half a cycle of B (its delta); footprint: both gaits'
  cycle footprints and B's half cycle (:func:`switch_primitives` says why);
- "start": from the straight body at rest (the map's start) into gait B: CPGSchedule.ramped_start.

Slow gaits also get a multi-cycle primitive "<gait>x<n>" (:func:`multi_cycle_primitives`).

Reduced amplitudes (settings.reduced_amplitudes, for the gaits of settings.reduced_gaits) are gaits of
their own, named "<gait>@<fraction>", whose CPG parameters are the preset's with the amplitudes scaled
(:attr:`PrimitiveTable.params`).

The table is computed once per robot + gait + CPG + ROM + table settings and cached on disk (pickle in
cbuild.cache_dir(), keyed by a hash of all of them, written atomically: table.py load_primitive_table).
``engine="mujoco"`` measures the same primitives in the MuJoCo simulation instead (mujoco_table.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.lattice.footprint import link_segments, swept_footprint, to_frame
from cobra_cli.planning.lattice.settings import LatticeSettings
from cobra_cli.robot.cpg import CPGParams, CPGSchedule, CPGSettings, start_state
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import ROMSettings

TABLE_VERSION = 5  # bump when the measurement changes: it is part of the cache key
REST = ""  # the gait name of the straight body at rest (the map's start)
COVER_CELL_M = 0.3  # cell of the footprints' disc covers (collision.py HybridChecker); 0.15 measured no faster


@dataclass(frozen=True)
class Primitive:
    """One motion primitive (module docstring). ``gait``: the gait in force at its end (the gait run
    during it for cycle/half); ``from_gait``: the gait at its start (== gait for cycle/half, REST for start)."""

    name: str
    kind: str
    gait: str
    from_gait: str
    delta: np.ndarray
    duration: float
    footprint: Polygon
    com_path: np.ndarray | None = None  # (M, 2) the CoM along the primitive, start frame (half: both halves)

    @property
    def distance(self) -> float:
        return float(np.hypot(self.delta[0], self.delta[1]))


@dataclass(frozen=True)
class PrimitiveTable:
    """All primitives, the gait names (presets and reduced-amplitude variants), their CPG parameters,
    the engine that measured them and the cache key."""

    primitives: tuple[Primitive, ...]
    gaits: tuple[str, ...]
    params: dict[str, CPGParams]
    engine: str
    key: str
    info: dict = field(default_factory=dict)
    covers: tuple = ()  # per primitive: collision.disc_cover of its footprint (centres, radii, inside)

    def by_name(self, name: str) -> Primitive:
        for p in self.primitives:
            if p.name == name:
                return p
        raise KeyError(name)

    def successors(self, gait: str) -> tuple[int, ...]:
        """Indices of the primitives that can follow a state whose gait is ``gait`` (REST at the start)."""
        cache = self.__dict__.setdefault("_succ", {})
        if gait not in cache:
            cache[gait] = tuple(i for i, p in enumerate(self.primitives) if p.from_gait == gait)
        return cache[gait]

    @property
    def max_speed(self) -> float:
        """Fastest translation speed of any cycle primitive, m/s (the heuristic's divisor)."""
        return max(p.distance / p.duration for p in self.primitives if p.kind in ("cycle", "half"))

    def rows(self) -> list[dict]:
        """One JSON-ready row per primitive (no footprint geometry; its area and extent)."""
        out = []
        for p in self.primitives:
            b = p.footprint.bounds
            out.append({"name": p.name, "kind": p.kind, "from": p.from_gait, "gait": p.gait,
                        "dx_m": float(p.delta[0]), "dy_m": float(p.delta[1]), "dpsi_rad": float(p.delta[2]),
                        "duration_s": p.duration, "footprint_area_m2": p.footprint.area,
                        "footprint_bounds_m": list(b)})
        return out


# ---- gaits of the table ------------------------------------------------------------------------------

def table_gaits(gaits: dict, settings: LatticeSettings) -> dict[str, CPGParams]:
    """{name: CPGParams}: the presets in settings.gaits, then their reduced-amplitude variants."""
    out: dict[str, CPGParams] = {}
    for name in settings.gaits:
        if name not in gaits:
            raise InvalidInput(f"lattice settings: gaits: unknown gait preset {name!r}; presets: {', '.join(gaits)}")
        out[name] = gaits[name].params
    for name in settings.reduced_gaits:
        if name not in out:
            raise InvalidInput(f"lattice settings: reduced_gaits: {name!r} is not in gaits")
        for a in settings.reduced_amplitudes:
            p = gaits[name].params
            out[f"{name}@{a:g}"] = dataclasses.replace(p, amplitude=p.amplitude * a)
    return out


def _period_steps(params: CPGParams, dt: float) -> int:
    f = float(np.mean(params.frequency)) / (2 * np.pi)
    return int(round(1.0 / f / dt))


def ramp_duration(u_from: np.ndarray, u_to: np.ndarray, cpg_settings: CPGSettings) -> float:
    """Time the rate-limited ramp from u_from to u_to takes (robot/cpg.py ramp_rows), s."""
    sched = CPGSchedule(np.array([0.0]), u_from[None, :]).then(0.0, u_to, cpg_settings)
    steps = max(1, int(round(cpg_settings.ramp.row_period_s / cpg_settings.dt)))
    return float(sched.t[-1]) + steps * cpg_settings.dt


# ---- measurement with the kinematic motion model ----------------------------------------------------

def _com_path(c: np.ndarray, h: np.ndarray, a: int, b: int) -> np.ndarray:
    return to_frame(c[a : b + 1, :2], (c[a, 0], c[a, 1], h[a]))


def _rel(c: np.ndarray, h: np.ndarray, a: int, b: int) -> np.ndarray:
    d = to_frame(c[b, :2][None, :], (c[a, 0], c[a, 1], h[a]))[0]
    return np.array([d[0], d[1], h[b] - h[a]])


def _sweep(desc, kin, X: np.ndarray, c, h, a: int, b: int, max_step: float) -> np.ndarray:
    """Capsule axes (S, N, 2, 2) of base states X[a..b] in the CoM frame at a, thinned to the samples where
    some capsule end has moved more than ``max_step`` since the last kept one (and the last sample)."""
    P, R = kin.fk_frames_batch(X[a : b + 1])
    seg = to_frame(link_segments(desc, P, R), (c[a, 0], c[a, 1], h[a]))
    keep, last = [0], seg[0]
    for k in range(1, len(seg)):
        if np.max(np.abs(seg[k] - last)) > max_step or k == len(seg) - 1:
            keep.append(k)
            last = seg[k]
    return seg[keep]


def measure_model_table(desc: RobotDescription, params: dict[str, CPGParams], cpg_settings: CPGSettings,
                        rom_settings: ROMSettings, settings: LatticeSettings) -> list[Primitive]:
    """The primitives of module docstring measured with the kinematic motion model (robot/motion.py)."""
    from cobra_cli.robot.motion import MotionModel

    mm = MotionModel(desc, rom_settings, cpg_settings)
    kin, dt, r = mm.kin, mm.cpg.dt, float(desc.radius)
    S, simp, W = settings.footprint_sample_step_m, settings.footprint_simplify_m, settings.warmup_cycles
    prims: list[Primitive] = []
    steady: dict[str, tuple] = {}
    for name, p in params.items():
        n = _period_steps(p, dt)
        x0 = mm.cpg.initial_state(p, settled=True)
        U = np.broadcast_to(p.as_vector(), ((W + 1) * n, 3 * desc.n_joints - 1))
        Xc, q, _ = mm.cpg.rollout(x0, U)
        run = mm.run_joints(q, dt, (0.0, 0.0, 0.0))
        c, h = run.rom.P_com, run.rom.heading
        k0, kh, k1 = W * n, W * n + n // 2, (W + 1) * n
        steady[name] = (Xc[k0], run, k0)
        full = _rel(c, h, k0, k1)
        half = 0.5 * (_rel(c, h, k0, kh) + _rel(c, h, kh, k1))
        fp_full = swept_footprint(_sweep(desc, kin, run.X_b, c, h, k0, k1, S), r, simp)
        halves = [_sweep(desc, kin, run.X_b, c, h, a, b, S) for a, b in ((k0, kh), (kh, k1))]
        fp_half = swept_footprint(np.concatenate(halves), r, simp)
        cp_half = np.vstack([_com_path(c, h, k0, kh), _com_path(c, h, kh, k1)])
        prims.append(Primitive(f"{name}", "cycle", name, name, full, n * dt, fp_full, _com_path(c, h, k0, k1)))
        prims.append(Primitive(f"{name}/2", "half", name, name, half, 0.5 * n * dt, fp_half, cp_half))
    # starts: the ramp from the straight body at rest into B (CPGSchedule.ramped_start), on the motion model
    for b_name, pb in params.items():
        sched = CPGSchedule.ramped_start(pb, cpg_settings)
        T = ramp_duration(np.asarray(sched.U)[0], pb.as_vector(), cpg_settings) + settings.switch_settle_s
        ns = int(round(T / dt))
        _, q, _ = mm.cpg.rollout(start_state(mm.cpg, sched), sched.step_inputs(ns, dt))
        run = mm.run_joints(q, dt, (0.0, 0.0, 0.0))
        c, h = run.rom.P_com, run.rom.heading
        seg = _sweep(desc, kin, run.X_b, c, h, 0, ns, S)
        prims.append(Primitive(f"rest->{b_name}", "start", b_name, REST, _rel(c, h, 0, ns), ns * dt,
                               swept_footprint(seg, r, simp), _com_path(c, h, 0, ns)))
    prims.extend(multi_cycle_primitives(prims, settings.multi_cycle_min_m, extra=settings.multi_cycle_extra))
    prims.extend(switch_primitives(prims, params, cpg_settings, settings))
    return prims


def multi_cycle_primitives(prims: list[Primitive], min_m: float, max_cycles: int = 4,
                           extra: tuple[int, ...] = ()) -> list[Primitive]:
    """For each gait whose cycle moves less than ``min_m`` (the crawl: 6 cm), its cycle repeated n times
    (n = ceil(min_m / distance), at most ``max_cycles``), named "<gait>x<n>": a search bin larger than
    one cycle's step would otherwise swallow it; also the same gait ``extra`` times in a row (longer crawl
    chains: a corridor in few search steps; straight gaits only). Footprint: the union of the cycles'
    footprints placed along it."""
    out = []
    for p in prims:
        if p.kind != "cycle" or p.distance >= min_m or p.distance <= 1e-3 or abs(p.delta[2]) > 0.1:
            continue
        n0 = int(min(max_cycles, np.ceil(min_m / p.distance)))
        if n0 < 2:
            continue
        more = extra if abs(p.delta[2]) < 0.01 else ()
        for n in sorted({n0, *(k for k in more if k > n0)}):
            out.append(_repeat(p, n))
    return out


def _repeat(p: Primitive, n: int) -> Primitive:
    """The cycle primitive p n times in a row (:func:`multi_cycle_primitives`)."""
    from cobra_cli.planning.lattice.footprint import from_frame

    pose, parts, paths = np.zeros(3), [], []
    ring = np.asarray(p.footprint.exterior.coords)
    for _ in range(n):
        parts.append(Polygon(from_frame(ring, pose)))
        if p.com_path is not None:
            paths.append(from_frame(np.asarray(p.com_path), pose))
        c, s_ = np.cos(pose[2]), np.sin(pose[2])
        pose = pose + np.array([c * p.delta[0] - s_ * p.delta[1], s_ * p.delta[0] + c * p.delta[1], p.delta[2]])
    fp = shapely.union_all(parts)
    fp = Polygon(fp.exterior) if fp.geom_type == "Polygon" else fp.convex_hull
    return Primitive(f"{p.gait}x{n}", "cycle", p.gait, p.gait, pose, n * p.duration, fp,
                     np.vstack(paths) if paths else None)


def switch_primitives(prims: list[Primitive], params: dict[str, CPGParams], cpg_settings: CPGSettings,
                      settings: LatticeSettings) -> list[Primitive]:
    """Gait changes A -> B: the ramp in place (the motion model's prediction along a changing phase wave
    is not trustworthy: a pitch-wave reversal has its level frame jump by a metre), lasting the ramp time
    plus settings.switch_settle_s, followed by half a cycle of B, so that every primitive moves (a change
    that stayed in place would land in its own search bin); footprint: the union of both gaits' cycle
    footprints and B's half cycle."""
    cycle = {p.gait: p for p in prims if p.kind == "cycle" and p.name == p.gait}
    half = {p.gait: p for p in prims if p.kind == "half"}
    out = []
    for b_name, pb in params.items():
        for a_name, pa in params.items():
            if a_name == b_name:
                continue
            T = ramp_duration(pa.as_vector(), pb.as_vector(), cpg_settings) + settings.switch_settle_s
            fp = shapely.union_all([cycle[a_name].footprint, cycle[b_name].footprint, half[b_name].footprint])
            fp = Polygon(fp.exterior) if fp.geom_type == "Polygon" else fp.convex_hull
            h = half[b_name]
            out.append(Primitive(f"{a_name}->{b_name}", "switch", b_name, a_name, h.delta.copy(), T + h.duration, fp,
                                 h.com_path))
    return out


def compare_tables(a: PrimitiveTable, b: PrimitiveTable) -> list[dict]:
    """Per primitive present in both: the two deltas and durations and their differences (b - a):
    translation difference |d(dx, dy)| m, heading difference rad, and the footprints' symmetric
    difference area over a's area."""
    rows = []
    for pa in a.primitives:
        try:
            pb = b.by_name(pa.name)
        except KeyError:
            continue
        d = pb.delta - pa.delta
        sym = pa.footprint.symmetric_difference(pb.footprint).area / max(pa.footprint.area, 1e-12)
        rows.append({"name": pa.name, "kind": pa.kind, "a": [float(v) for v in pa.delta],
                     "b": [float(v) for v in pb.delta], "translation_diff_m": float(np.hypot(d[0], d[1])),
                     "heading_diff_rad": float(d[2]), "duration_a_s": pa.duration, "duration_b_s": pb.duration,
                     "footprint_sym_diff": float(sym)})
    return rows
