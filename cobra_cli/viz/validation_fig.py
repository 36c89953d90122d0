"""Figures of the ROM validation against MuJoCo, after the paper's Figs. "contact-signal", "com-pred",
"contact" and "forces". Each function returns a matplotlib Figure; the caller saves it with
cobra_cli.io.save_figure."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def contact_signal_figure(t: np.ndarray, C_rom: np.ndarray, C_phys: np.ndarray, links: list[int],
                          label: str = "ROM estimate (eq. 7)", C_model: np.ndarray | None = None,
                          model_label: str = "model"):
    """Paper Fig. "contact-signal": the ROM estimate (eq. 7, or its form named by ``label``) against the
    simulation's contact for the given links (1-based); binary signals drawn with a small offset.
    t (T,), C_* (T, N) bool; C_model: a second estimate (``model_label``), drawn and scored too."""
    plt = _plt()
    fig, axes = plt.subplots(len(links), 1, figsize=(8, 1.8 * len(links) + 0.6), sharex=True, squeeze=False)
    for ax, link in zip(axes[:, 0], links, strict=True):
        i = link - 1
        agree = float(np.mean(C_rom[:, i] == C_phys[:, i]))
        ax.step(t, C_phys[:, i].astype(float), where="post", color="k", lw=1.4, label="MuJoCo contact")
        ax.step(t, C_rom[:, i].astype(float) * 0.94 + 0.03, where="post", color="tab:orange", lw=1.1,
                label=label)
        title = f"link {link}: agreement {agree:.2f}"
        if C_model is not None:
            ax.step(t, C_model[:, i].astype(float) * 0.88 + 0.06, where="post", color="tab:blue", lw=1.0,
                    label=model_label)
            m_agree = float(np.mean(C_model[:, i] == C_phys[:, i]))
            title = f"link {link}: agreement {m_agree:.2f} (blue), {agree:.2f} (orange)"
        ax.set_yticks([0, 1], ["off", "on"])
        ax.set_ylim(-0.15, 1.2)
        ax.set_ylabel(f"link {link}")
        ax.set_title(title, fontsize=9, loc="right")
    axes[0, 0].legend(loc="upper left", fontsize=8, ncol=3 if C_model is not None else 2)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def com_prediction_figure(t: np.ndarray, com: np.ndarray, start: np.ndarray, pred: np.ndarray,
                          open_loop: np.ndarray | None = None, summary: dict | None = None):
    """Paper Fig. "com-pred": (top) the simulated CoM path in the XY plane coloured by time (thick)
    with the short predictions from each reset (thin offshoots, same colour map); (below) x and y
    against time. t (T,), com (T, 3), start (H,) sample indices, pred (H, S, 3); open_loop (T, 3)."""
    plt = _plt()
    from matplotlib.collections import LineCollection

    fig = plt.figure(figsize=(11, 9))
    gs = fig.add_gridspec(3, 2, height_ratios=[2.2, 1, 1], width_ratios=[1.4, 1])
    cmap = plt.get_cmap("viridis")
    norm = plt.Normalize(float(t[0]), float(t[-1]))
    dt = float(t[1] - t[0])
    pts = com[:, None, :2]
    seg = np.concatenate([pts[:-1], pts[1:]], axis=1)
    # zoom: about 1 s in the middle of the run, so that the 0.1 s offshoots are visible
    k_mid = len(t) // 2
    k0, k1 = max(0, k_mid - int(0.5 / dt)), min(len(t) - 1, k_mid + int(0.5 / dt))
    for col, zoom in ((0, False), (1, True)):
        ax = fig.add_subplot(gs[0, col])
        lc = LineCollection(seg, cmap=cmap, norm=norm, linewidths=6 if zoom else 5, alpha=0.45)
        lc.set_array(t[:-1])
        ax.add_collection(lc)
        for k, p in zip(start, pred, strict=True):
            if zoom and not (k0 <= k <= k1):
                continue
            ax.plot(p[:, 0], p[:, 1], color=cmap(norm(t[k])), lw=1.2 if zoom else 0.8)
            ax.plot(p[-1, 0], p[-1, 1], ".", color=cmap(norm(t[k] + dt * (len(p) - 1))), ms=4 if zoom else 2)
        if open_loop is not None and not zoom:
            ax.plot(open_loop[:, 0], open_loop[:, 1], "--", color="0.4", lw=1, label="open-loop prediction")
            ax.legend(loc="best", fontsize=8)
        if zoom:
            xs, ys = com[k0 : k1 + 1, 0], com[k0 : k1 + 1, 1]
            pad = 0.02
            ax.set_xlim(xs.min() - pad, xs.max() + pad)
            ax.set_ylim(ys.min() - pad, ys.max() + pad)
            ax.set_title(f"zoom: t = {t[k0]:.1f} .. {t[k1]:.1f} s", fontsize=10)
        else:
            ax.autoscale_view()
            title = "CoM: simulation (thick) and 0.1 s predictions (thin)"
            if summary:
                title += (f"\nmedian error {1000 * summary['median_error_m']:.1f} mm, "
                          f"median relative {summary['median_relative_error']:.2f}")
            ax.set_title(title, fontsize=10)
        ax.set_aspect("equal", adjustable="box" if zoom else "datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.colorbar(lc, ax=ax, label="time (s)", fraction=0.05)
    for j, name in enumerate(("x", "y")):
        a = fig.add_subplot(gs[1 + j, :])
        a.plot(t, com[:, j], color="k", lw=2.0, alpha=0.6, label="simulation")
        for n, (k, p) in enumerate(zip(start, pred, strict=True)):
            tt = t[k] + dt * np.arange(len(p))
            a.plot(tt, p[:, j], color="tab:red", lw=1.0, label="prediction" if n == 0 else None)
        if open_loop is not None:
            a.plot(t, open_loop[:, j], "--", color="0.4", lw=1, label="open loop")
        a.set_ylabel(f"{name} (m)")
        if j == 0:
            a.legend(loc="best", fontsize=8)
    a.set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def contact_raster_figure(t: np.ndarray, contacts: np.ndarray, contact_xy: np.ndarray | None = None,
                          contact_link: np.ndarray | None = None, C_rom: np.ndarray | None = None):
    """Paper Fig. "contact": (left) contact raster, link against time (MuJoCo, and the ROM estimate
    outlined if given); (right) the ground contact locations of each link over the run.
    contacts (T, N) bool; contact_xy (M, 2) and contact_link (M,) 0-based."""
    plt = _plt()
    N = contacts.shape[1]
    has_xy = contact_xy is not None and len(contact_xy) > 0
    fig, axes = plt.subplots(1, 2 if has_xy else 1, figsize=(13 if has_xy else 8, 4.5), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1] if has_xy else [1]})
    ax = axes[0, 0]
    ax.imshow(contacts.T, aspect="auto", interpolation="nearest", cmap="Greys", origin="lower",
              extent=(float(t[0]), float(t[-1]), 0.5, N + 0.5), vmin=0, vmax=1)
    if C_rom is not None:
        ax.contour(t, np.arange(1, N + 1), C_rom.T.astype(float), levels=[0.5], colors="tab:orange",
                   linewidths=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("link (1 = head)")
    ax.set_title("ground contact per link (black: MuJoCo" + (", orange: ROM eq. 7)" if C_rom is not None
                                                             else ")"), fontsize=10)
    if has_xy:
        a = axes[0, 1]
        cmap = plt.get_cmap("turbo")
        sc = a.scatter(contact_xy[:, 0], contact_xy[:, 1], c=contact_link + 1, cmap=cmap, s=2,
                       vmin=1, vmax=N)
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel("x (m)")
        a.set_ylabel("y (m)")
        a.set_title("ground contact locations", fontsize=10)
        fig.colorbar(sc, ax=a, label="link")
    fig.tight_layout()
    return fig


def ground_force_figure(t: np.ndarray, grf: np.ndarray, weight_n: float | None = None):
    """Paper Fig. "forces": per-link vertical ground reaction force against time (heat map) and the
    total against the robot's weight. grf (T, N) in N."""
    plt = _plt()
    N = grf.shape[1]
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    im = a0.imshow(grf.T, aspect="auto", interpolation="nearest", origin="lower", cmap="magma_r",
                   extent=(float(t[0]), float(t[-1]), 0.5, N + 0.5),
                   vmin=0, vmax=float(np.percentile(grf, 99.5)) if grf.any() else 1.0)
    fig.colorbar(im, ax=a0, label="vertical force (N)")
    a0.set_ylabel("link (1 = head)")
    a0.set_title("ground reaction force per link", fontsize=10)
    a1.plot(t, grf.sum(axis=1), color="k", lw=0.8, label="sum over links")
    if weight_n is not None:
        a1.axhline(weight_n, color="tab:red", ls="--", lw=1, label=f"weight {weight_n:.1f} N")
    a1.set_xlabel("time (s)")
    a1.set_ylabel("force (N)")
    a1.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def validation_figures(report, out_dir, settings, desc) -> list:
    """Write the figures of a ROM validation (sim/validation.py ValidationReport; ``settings``: its
    MujocoSettings, ``desc``: the RobotDescription) to DIR (atomic, via cobra_cli.io). Returns the paths."""
    from pathlib import Path

    from cobra_cli.io import save_figure

    out = Path(out_dir)
    r = report.run
    links = [k for k in settings.validation.contact_links if 1 <= k <= desc.n_links] or [1, desc.n_links]
    est = report.diagnostics.get("contact_estimate", {})
    label = "ROM estimate (eq. 7)"
    if est.get("form") == "low_point":
        label = f"ROM estimate (eq. 7 on link low points, {1000 * est['epsilon_m']:g} mm)"
    p, gc = report.prediction, r.ground_contacts
    return [
        save_figure(contact_signal_figure(r.t, report.contact.C_rom, report.contact.C_phys, links, label,
                                          report.contact_model.C_rom, "NMPC model (eq. 7, commanded joints)"),
                    out / "contact_signal.png"),
        save_figure(com_prediction_figure(r.t, r.com, p.start, p.com, report.open_loop.com, p.summary()),
                    out / "com_pred.png"),
        save_figure(contact_raster_figure(r.t, r.contacts, gc.pos[:, :2], gc.link, report.contact.C_rom),
                    out / "contacts.png"),
        save_figure(ground_force_figure(r.t, r.grf, float(r.mass.sum() * 9.81)), out / "forces.png"),
    ]
