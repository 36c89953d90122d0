"""Swept footprint of a primitive: the links over the motion, each a capsule of the link radius.

Each link is the capsule MuJoCo builds for it (robot/rom.py link_half_sizes "capsule": its straight part
spans the link joint to joint, radius configs/cobra.yaml links.radius), projected onto the ground. The
footprint is the union of these capsules over body shapes sampled along the motion and of what each
sweeps between two samples (:func:`swept_footprint`), then simplified (after an equal outward buffer, so the simplified polygon still contains the union). The box
links of the default MuJoCo model are 2r x 2r: rolled about their axis their corners reach up to
(sqrt 2 - 1) r = 1.5 cm beyond the capsule, which the planning margin covers.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import link_geom_offsets, link_half_sizes


def link_segments(desc: RobotDescription, P: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Planar capsule axes (T, N, 2, 2) [sample, link, end, xy] from link origins P (T, 3, N) and
    orientations R (T, N, 3, 3)."""
    hx = link_half_sizes(desc, "capsule")[:, 0]
    off = link_geom_offsets(desc)
    ax = R[:, :, :, 0]  # (T, N, 3) link x axes
    o = np.transpose(P, (0, 2, 1))  # (T, N, 3)
    a = o + ax * (off - hx)[None, :, None]
    b = o + ax * (off + hx)[None, :, None]
    return np.stack([a[..., :2], b[..., :2]], axis=2)


def to_frame(xy: np.ndarray, pose) -> np.ndarray:
    """World points (..., 2) into the frame of pose (x, y, heading)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = xy - np.asarray(pose[:2], float)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)


def from_frame(xy: np.ndarray, pose) -> np.ndarray:
    """Points (..., 2) in the frame of pose (x, y, heading) into the world."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.stack([c * xy[..., 0] - s * xy[..., 1] + pose[0], s * xy[..., 0] + c * xy[..., 1] + pose[1]], -1)


def swept_footprint(segments: np.ndarray, radius: float, simplify_m: float) -> Polygon:
    """Union of the capsules ``segments`` (T, N, 2, 2) of ``radius`` and of the areas they sweep between
    consecutive samples (each link's two consecutive axes: the convex hull of their four ends holds every
    segment between them when the ends move linearly), simplified outward (module docstring). Returns
    one Polygon without holes (an obstacle inside the swept area is a collision)."""
    seg = np.asarray(segments, float)
    if seg.shape[0] > 1:
        quads = np.concatenate([seg[:-1], seg[1:]], axis=2).reshape(-1, 4, 2)  # (T-1) * N hulls of 4 ends
        parts = shapely.convex_hull(shapely.multipoints(quads))
    else:
        parts = shapely.linestrings(seg.reshape(-1, 2, 2))
    body = shapely.union_all(shapely.buffer(parts, radius, quad_segs=4))
    body = body.buffer(simplify_m, quad_segs=2).simplify(simplify_m, preserve_topology=True)
    if body.geom_type != "Polygon":
        body = body.convex_hull
    return Polygon(body.exterior)
