"""Figure of a simulation run (``sim.png``): CoM path with body snapshots and their bounding boxes
(eq. 6, drawn in the CoM frame), and the contact raster per link (eq. 7). If the result carries
ground reaction forces (``grf``, the MuJoCo engine) a GRF raster is added below."""

from __future__ import annotations

import numpy as np

from cobra_cli.sim.result import SimResult


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _box_corners(com, heading, half, center) -> np.ndarray:
    """(5, 2) closed outline of the ground box (:func:`cobra_cli.robot.rom.box_corners`)."""
    from cobra_cli.robot.rom import box_corners

    B = box_corners(com, heading, half, center)
    return np.vstack([B, B[:1]])


def sim_figure(result: SimResult, snapshots: int = 6, world=None, title: str | None = None, task=None):
    """Return the matplotlib Figure for ``result``; ``task`` (planfile.PlanTask, a plan replay) adds the
    plan's corridor polygons and the goal with its tolerance circle."""
    plt = _plt()
    has_grf = result.grf is not None and np.size(result.grf) > 0
    nrows = 3 if has_grf else 2
    heights = [3.0, 1.2] + ([1.2] if has_grf else [])
    fig, axes = plt.subplots(nrows, 1, figsize=(8, sum(heights) * 1.6 + 0.5), gridspec_kw={"height_ratios": heights})
    ax = axes[0]
    if world is not None:
        for ob in world.obstacles:
            g = ob.geometry
            xs, ys = g.exterior.xy
            ax.fill(xs, ys, color="0.6", alpha=0.7, lw=0)
    if task is not None:
        from cobra_cli.viz.draw import draw_corridor, draw_goal

        draw_corridor(ax, task.corridor or [])
        draw_goal(ax, task.goal, task.goal_tolerance)
    com = result.com
    T = len(result.t)
    ax.plot(com[:, 0], com[:, 1], color="tab:blue", lw=1.5, label="CoM path")
    ax.plot(com[0, 0], com[0, 1], "o", color="tab:green", label="start")
    ax.plot(com[-1, 0], com[-1, 1], "s", color="tab:red", label="end")
    idx = np.unique(np.linspace(0, T - 1, max(snapshots, 2)).round().astype(int))
    cmap = plt.get_cmap("viridis")
    for j, k in enumerate(idx):
        col = cmap(j / max(len(idx) - 1, 1))
        if result.links is not None:
            P = result.links[k]
            ax.plot(P[0], P[1], "-", color=col, lw=2.0, alpha=0.9)
            ax.plot(P[0, 0], P[1, 0], "o", color=col, ms=4)  # head
            on = result.contacts[k]
            ax.plot(P[0, on], P[1, on], ".", color="k", ms=4)
        center = result.box_center[k] if result.box_center is not None else np.zeros(3)
        B = _box_corners(com[k], result.heading[k], result.box_half_extents[k], center)
        ax.plot(B[:, 0], B[:, 1], "--", color=col, lw=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    s = result.summary()
    o = result.outcome
    scored = "" if not o else (
        f"\n{'reached' if o['reached'] else 'not reached'}, {o['final_distance_m']:.3f} m from the goal"
        + ("" if o.get("corridor_violation_max_m") is None else f", box out of the corridor by at most {o['corridor_violation_max_m']:.3f} m"))
    ax.set_title(
        title
        or f"{result.engine}: {result.source}  {s['duration_s']:.1f} s, CoM moved {s['distance_m']:.2f} m, "
        f"turned {np.degrees(s['turn_rad']):.0f} deg (snapshots: body, head dot, contacts black, box dashed)" + scored,
        fontsize=9,
    )
    ax = axes[1]
    C = np.asarray(result.contacts, float).T
    ax.imshow(C, aspect="auto", interpolation="nearest", cmap="Greys", vmin=0, vmax=1,
              extent=[result.t[0], result.t[-1], C.shape[0] + 0.5, 0.5])
    ax.set_ylabel("link (1 = head)")
    ax.set_title("contact per link (eq. 7), black = in contact", fontsize=9)
    if has_grf:
        ax.set_xticklabels([])
        ax = axes[2]
        G = np.asarray(result.grf, float)
        if G.ndim == 3:
            G = np.linalg.norm(G, axis=-1)
        im = ax.imshow(G.T, aspect="auto", interpolation="nearest", cmap="magma",
                       extent=[result.t[0], result.t[-1], G.shape[1] + 0.5, 0.5])
        fig.colorbar(im, ax=ax, label="N", pad=0.01)
        ax.set_ylabel("link")
        ax.set_title("ground reaction force per link", fontsize=9)
    ax.set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def sim_animation(result: SimResult, path, fps: int = 20, world=None, task=None) -> None:
    """Top-view animation of the run (body, box, CoM trail) written to ``path`` (.gif with Pillow;
    .mp4 needs ffmpeg); ``task`` (a plan replay) adds the plan's corridor polygons. The caller writes
    through cobra_cli.io.atomic_path."""
    if result.links is None:
        raise ValueError("the result has no link positions to animate")
    center = result.box_center if result.box_center is not None else np.zeros((len(result.t), 3))
    body_animation(path, result.t, result.links, result.com, result.heading, result.box_half_extents, center,
                   contacts=result.contacts, world=world, label=result.engine, fps=fps,
                   polygons=None if task is None or not task.corridor else list(task.corridor))


def body_animation(path, t, links, com, heading, half, center, contacts=None, world=None, polygons=None,
                   active=None, label: str = "", fps: int = 20, max_frames: int = 400) -> None:
    """Top-view animation: body (links (T, 3, N)), its box (eq. 6: com (T, 2+), heading (T,), half
    extents (T, 2+), box centre in CoM-frame coordinates (T, 2+)), CoM trail, contacts (T, N) bool, the
    map's obstacles and corridor polygons (list of (V, 2) vertices; the active one, index active (T,),
    highlighted). At most ``max_frames`` frames at ``fps``; .gif with Pillow, .mp4 with ffmpeg."""
    plt = _plt()
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.patches import Polygon as MplPolygon

    t = np.asarray(t, float)
    T = len(t)
    dt = float(t[1] - t[0]) if T > 1 else 1.0
    step = max(1, int(round(1.0 / (fps * dt))), int(np.ceil(T / max_frames)))
    frames = np.arange(0, T, step)
    fig, ax = plt.subplots(figsize=(6, 6))
    if world is not None:
        for ob in world.obstacles:
            xs, ys = ob.geometry.exterior.xy
            ax.fill(xs, ys, color="0.6", alpha=0.7, lw=0)
        if getattr(world, "goal", None) is not None:
            ax.plot(*world.goal, "*", color="tab:red", ms=12)
    patches = []
    for V in polygons or ():
        pp = MplPolygon(np.asarray(V), closed=True, fc=(0.2, 0.5, 1.0, 0.08), ec=(0.1, 0.3, 0.9, 0.5), lw=0.8)
        ax.add_patch(pp)
        patches.append(pp)
    P = np.asarray(links, float)
    pad = 0.3
    if world is not None:
        xmin, ymin, xmax, ymax = world.bounds
        ax.set_xlim(max(xmin, P[:, 0].min() - 1.0), min(xmax, P[:, 0].max() + 1.0))
        ax.set_ylim(max(ymin, P[:, 1].min() - 1.0), min(ymax, P[:, 1].max() + 1.0))
    else:
        ax.set_xlim(P[:, 0].min() - pad, P[:, 0].max() + pad)
        ax.set_ylim(P[:, 1].min() - pad, P[:, 1].max() + pad)
    ax.set_aspect("equal")
    (body,) = ax.plot([], [], "-o", color="tab:blue", ms=3, lw=2)
    (cont,) = ax.plot([], [], "o", color="k", ms=4)
    (box,) = ax.plot([], [], "--", color="tab:orange", lw=1)
    (trail,) = ax.plot([], [], "-", color="tab:green", lw=1)
    txt = ax.text(0.02, 0.96, "", transform=ax.transAxes, fontsize=9, va="top")
    com, heading = np.asarray(com, float), np.asarray(heading, float)
    half, center = np.asarray(half, float), np.asarray(center, float)

    def draw(k):
        body.set_data(P[k, 0], P[k, 1])
        if contacts is not None:
            on = np.asarray(contacts[k], bool)
            cont.set_data(P[k, 0, on], P[k, 1, on])
        B = _box_corners(com[k], heading[k], half[k], center[k])
        box.set_data(B[:, 0], B[:, 1])
        trail.set_data(com[: k + 1, 0], com[: k + 1, 1])
        if active is not None and patches:
            for i, pp in enumerate(patches):
                pp.set_facecolor((0.2, 0.5, 1.0, 0.3 if i == int(active[k]) else 0.08))
        txt.set_text(f"{label}  t = {t[k]:.2f} s")
        return body, cont, box, trail, txt

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    suffix = str(path).rsplit(".", 1)[-1].lower()
    writer = PillowWriter(fps=fps) if suffix == "gif" else FFMpegWriter(fps=fps)
    anim.save(str(path), writer=writer)
    plt.close(fig)
