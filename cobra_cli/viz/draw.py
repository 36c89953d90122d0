"""Drawing helpers shared by the figures (plan.png, sim.png and the animations)."""

from __future__ import annotations

import numpy as np


def draw_corridor(ax, polygons) -> None:  # noqa: ANN001
    """The corridor polygons (each (V, 2) vertices) as light patches on ``ax`` (plan.png and sim.png)."""
    from matplotlib.patches import Polygon as MplPolygon

    for k, V in enumerate(polygons):
        ax.add_patch(MplPolygon(np.asarray(V), closed=True, fc=(0.2, 0.5, 1.0, 0.12), ec=(0.1, 0.3, 0.9, 0.7),
                                lw=0.8, label="corridor" if k == 0 else None))


def draw_goal(ax, goal, tolerance: float) -> None:  # noqa: ANN001
    """The goal (2,) with its tolerance circle on ``ax`` (plan.png and sim.png)."""
    from matplotlib.patches import Circle

    ax.add_patch(Circle(tuple(goal[:2]), tolerance, fill=False, ec="tab:red", ls="--"))
    ax.plot(goal[0], goal[1], "*", color="tab:red", ms=10, label="goal")
