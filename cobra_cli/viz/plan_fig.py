"""plan.png: the map, obstacles, start (with the straight body) and goal, nominal path, corridor."""

from __future__ import annotations

import math

import numpy as np

from cobra_cli.planning.planfile import PlanRecord
from cobra_cli.viz.draw import draw_corridor, draw_goal
from cobra_cli.world.model import World


def plan_figure(world: World, record: PlanRecord, body: np.ndarray | None = None):  # noqa: ANN201
    """Matplotlib figure of a plan. body: optional (2, 2) head/tail points of the initial body."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle
    from matplotlib.patches import Polygon as MplPolygon

    xmin, ymin, xmax, ymax = world.bounds
    w, h = xmax - xmin, ymax - ymin
    scale = 8.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(max(3.0, w * scale) + 1.0, max(3.0, h * scale) + 0.6))
    ax.add_patch(MplPolygon([(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)], fill=False, lw=1.5, ec="k"))
    draw_corridor(ax, [poly.vertices for poly in record.corridor or ()])
    from matplotlib.collections import PatchCollection

    # one collection: 20,000 separate patches took seconds to add and draw
    ax.add_collection(PatchCollection(
        [Circle(o.params["center"], o.params["radius"]) if o.kind == "circle"
         else MplPolygon(np.asarray(o.geometry.exterior.coords), closed=True) for o in world.obstacles],
        fc="0.35", ec="k", lw=0.5))
    lat = (record.sections or {}).get("lattice")
    if isinstance(lat, dict) and lat.get("footprints"):
        draw_lattice(ax, lat)
    if record.nominal_path is not None:
        p = np.asarray(record.nominal_path)
        ax.plot(p[:, 0], p[:, 1], "-o", color="tab:orange", ms=2.5, lw=1.5, label="nominal CoM path")
    traj = record.sections.get("trajectory") if record.sections else None
    if isinstance(traj, dict) and traj.get("com") is not None and len(traj["com"]) > 1:
        _draw_trajectory(ax, traj)
    sx, sy, syaw = world.start
    if body is not None:
        ax.plot(body[:, 0], body[:, 1], "-", color="tab:green", lw=4, alpha=0.8, solid_capstyle="round", label="initial body")
        ax.plot(*body[0], "o", color="darkgreen", ms=5)  # head
    ax.plot(sx, sy, "o", color="tab:green", ms=6, label="start")
    ax.arrow(sx, sy, 0.15 * math.cos(syaw), 0.15 * math.sin(syaw), width=0.01, color="darkgreen")
    draw_goal(ax, world.goal, world.goal_tolerance)
    ax.set_xlim(xmin - 0.05 * w, xmax + 0.05 * w)
    ax.set_ylim(ymin - 0.05 * h, ymax + 0.05 * h)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    n = len(record.corridor or ())
    att = (record.sections or {}).get("gait_attempts") or []
    kept = next((i for i, a in enumerate(att) if a.get("kept")), None)
    plant = ((record.sections or {}).get("gait_plan") or {}).get("plant")
    ax.set_title(f"{world.name}: {record.status}" + (f", {n} corridor polygons" if n else "")
                 + (f", {plant} plant" if plant and plant != "model" else "")
                 + (f" (gait attempt {kept + 1} of {len(att)}: fallback path)" if kept else ""))
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return fig


def draw_lattice(ax, lat: dict) -> None:  # noqa: ANN001
    """A lattice plan (plan.json ``lattice`` section): each primitive's swept footprint coloured by its gait,
    the heading at each primitive boundary, and the gait sequence (with durations) as text."""
    from matplotlib.patches import Polygon as MplPolygon

    gaits = list(lat.get("gaits") or [])
    names = list(dict.fromkeys(gaits))
    cmap = __import__("matplotlib").colormaps["tab10"]
    colour = {g: cmap((i + 1) % 10) for i, g in enumerate(names)}  # blue (0) is the corridor's
    for k, V in enumerate(lat["footprints"]):
        g = gaits[k] if k < len(gaits) else "?"
        first = gaits.index(g) == k if g in gaits else False
        c = colour.get(g, (0.5, 0.5, 0.5, 1.0))
        ax.add_patch(MplPolygon(np.asarray(V), closed=True, fc=(*c[:3], 0.10), ec=(*c[:3], 0.8), lw=0.7,
                                label=f"footprint: {g}" if first else None))
    P = np.asarray(lat.get("poses") or [], float)
    if P.ndim == 2 and len(P):
        ax.quiver(P[:, 0], P[:, 1], np.cos(P[:, 2]), np.sin(P[:, 2]), color="tab:brown", scale=25, width=0.004,
                  zorder=5)
    durs = list(lat.get("durations") or [])
    seq, last = [], None
    for g, d in zip(gaits, durs, strict=False):  # runs of one gait: "gait x N (T s)"
        if seq and g == last:
            seq[-1][1] += 1
            seq[-1][2] += d
        else:
            seq.append([g, 1, d])
        last = g
    text = " -> ".join(f"{g} x{n} ({t:.1f}s)" for g, n, t in seq)
    pt = lat.get("predicted_time_s")
    if pt is not None:
        text += f"; predicted {pt:.1f} s, {lat.get('expansions', '?')} expansions in {lat.get('search_s', 0.0):.2f} s"
    import textwrap

    ax.text(0.01, 0.01, "\n".join(textwrap.wrap(text, 110)), transform=ax.transAxes, fontsize=6, va="bottom",
            ha="left", bbox={"fc": "white", "alpha": 0.8, "lw": 0})


def _draw_trajectory(ax, traj: dict, n_boxes: int = 8) -> None:  # noqa: ANN001
    """The closed-loop CoM path coloured by time, and the ROM's bounding box (eq. 6, about its centre)
    at ``n_boxes`` instants."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon as MplPolygon

    from cobra_cli.robot.rom import box_corners

    t = np.asarray(traj["t"], float)
    com = np.asarray(traj["com"], float)[:, :2]
    hd = np.asarray(traj["heading"], float)
    De = np.asarray(traj["box_half_extents"], float)[:, :2]
    bc = traj.get("box_center")
    bc = np.zeros((len(t), 2)) if bc is None else np.asarray(bc, float)[:, :2]
    seg = np.stack([com[:-1], com[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", lw=2.0, label="CoM trajectory (colour: time)")
    lc.set_array(t[:-1])
    ax.add_collection(lc)
    for k in np.unique(np.linspace(0, len(t) - 1, n_boxes).astype(int)):
        world_pts = box_corners(com[k], hd[k], De[k], bc[k])
        ax.add_patch(MplPolygon(world_pts, closed=True, fill=False, ec="tab:purple", lw=0.8, alpha=0.8))
    ax.plot([], [], color="tab:purple", lw=0.8, label="ROM box")


def plan_animation(world: World, record: PlanRecord, path, desc, fps: int = 10) -> None:
    """Animation of a gait plan (``cobra plan --gif FILE``): the body, its box (eq. 6) and the corridor
    (active polygon highlighted) over the closed-loop run. The body is the plan's joint angles placed by
    the motion model's ground rule with the trajectory's CoM and heading (a drawing of the plan, not a
    simulation) of the robot ``desc`` (RobotDescription). Raises ValueError if the plan has no gait trajectory."""
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.viz.sim_fig import body_animation

    sec = record.sections or {}
    traj, joints = sec.get("trajectory"), sec.get("joints")
    if not isinstance(traj, dict) or not isinstance(joints, dict) or len(traj.get("t", ())) < 2:
        raise ValueError("the plan has no gait trajectory to animate (run with --until gait)")
    t = np.asarray(traj["t"], float)
    com = np.asarray(traj["com"], float)
    hd = np.asarray(traj["heading"], float)
    half = np.asarray(traj["box_half_extents"], float)
    bc = np.asarray(traj.get("box_center", np.zeros((len(t), 2))), float)
    jt, jq = np.asarray(joints["t"], float), np.asarray(joints["q"], float)
    mm = MotionModel(desc)
    dt = float(t[1] - t[0])
    keep = np.arange(0, len(t), max(1, int(round(1.0 / (fps * dt)))))
    links = np.empty((len(keep), 3, desc.n_links))
    for i, k in enumerate(keep):
        q = jq[min(int(np.searchsorted(jt, t[k] - 1e-9)), len(jq) - 1)]
        P, _ = mm.place(mm.pose_from_com(q, com[k, :2], hd[k])[None, :], mm.level(q[None, :]))
        links[i] = P[0]
    polys = [np.asarray(p.vertices) for p in record.corridor or ()]
    active = np.asarray(traj.get("corridor_index", np.zeros(len(t))), int)[keep]
    body_animation(path, t[keep], links, com[keep], hd[keep], half[keep] + [desc.radius, desc.radius, 0.0],
                   bc[keep], world=world, polygons=polys, active=active, label=f"{world.name}: {record.status}",
                   fps=fps)
