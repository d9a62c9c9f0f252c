"""Support polygons and keeping the desired ZMP inside them."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from walker.interfaces import frozen_from
from walker.planning.footsteps import LEFT, sole_corners

__all__ = ["SoleSupport", "SupportPolygon", "foot_corners"]

# A point this far [m] or more from an edge's line is on the same side of it however n . p is
# rounded (the rounding differences are ~1e-16 m on walking-sized coordinates).
_DECISIVE = 1e-9


def foot_corners(
    centre: NDArray[np.float64], length: float, width: float, yaw: float = 0.0
) -> NDArray[np.float64]:
    """Corners of a foot sole [m], shape (4, 2): axis-aligned, or turned by ``yaw`` [rad] about
    its centre (counter-clockwise)."""
    if yaw != 0.0:
        return sole_corners(centre, yaw, length, width)
    hx, hy = 0.5 * length, 0.5 * width
    return centre + np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])


@dataclass(frozen=True)
class SupportPolygon:
    """A convex support polygon given by its half-planes n . p <= c."""

    vertices: NDArray[np.float64]  # counter-clockwise, (m, 2)
    normals: NDArray[np.float64]  # (m, 2)
    offsets: NDArray[np.float64]  # (m,)

    @classmethod
    def from_points(cls, points: NDArray[np.float64]) -> SupportPolygon:
        """The convex hull of ``points`` [m] (n, 2).

        Its edges, unit normals and offsets in floats, each rounded as the vectorised form
        rounds it (``np.roll(v, -1) - v``; the normals ``(e_y, -e_x)`` over
        ``np.linalg.norm(axis=1)``, a correctly rounded square root of ``x^2 + y^2``;
        ``einsum("ij,ij->i")``, the two products added to a zero, which makes a -0.0 sum +0.0):
        a polygon per support change, at a third of the vectorised form's cost."""
        exact = np.ascontiguousarray(points, dtype=np.float64)
        # counter-clockwise in 2-D
        vertices = points[list(_hull_vertices(exact.shape, exact.tobytes()))]
        corners = vertices.tolist()
        normals, offsets = [], []
        for (vx, vy), (wx, wy) in zip(corners, corners[1:] + corners[:1], strict=True):
            ex, ey = wx - vx, wy - vy
            nx, ny = ey, -ex
            norm = math.sqrt(nx * nx + ny * ny)
            nx, ny = nx / norm, ny / norm
            normals.append((nx, ny))
            offsets.append(0.0 + (nx * vx + ny * vy))
        # every field given, the tables set below: __post_init__ would make them again
        polygon = frozen_from(
            cls, {"vertices": vertices, "normals": np.array(normals), "offsets": np.array(offsets)}
        )
        # (n_x, n_y, offset) per edge as floats, for contains' fast path
        rows = [(nx, ny, c) for (nx, ny), c in zip(normals, offsets, strict=True)]
        polygon._set_tables(rows, _segments(corners))
        return polygon

    def __post_init__(self) -> None:
        # (n_x, n_y, offset) per edge as floats, for contains' fast path
        rows = [(*n, c) for n, c in zip(self.normals.tolist(), self.offsets.tolist(), strict=True)]
        self._set_tables(rows, _segments(self.vertices.tolist()))

    def _set_tables(self, rows: list[tuple], segments: list[tuple]) -> None:
        """The per-edge float tables (``rows``: n_x, n_y, offset; ``segments``: vertex x, y,
        edge x, y, squared length) and the half-planes' rows as an array, for the controller's
        kernel (walker.control.tick)."""
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_segments", segments)
        object.__setattr__(self, "edge_rows", np.array(rows, dtype=float).reshape(-1, 3))

    def contains(self, point: NDArray[np.float64], tol: float = 1e-12) -> bool:
        # Fast path in floats, decisive when every edge is clearly on one side: BLAS rounds
        # n . p another way (fused multiply-add), but by far less than _DECISIVE.
        x, y = point.tolist()
        for nx, ny, c in self._rows:
            gap = nx * x + ny * y - (c + tol)
            if gap < -_DECISIVE:
                continue
            if gap > _DECISIVE:
                return False
            break  # too close to an edge to tell in floats (or NaN): decide as numpy does
        else:
            return True
        return bool((self.normals @ point <= self.offsets + tol).all())

    def distance_outside(self, point: NDArray[np.float64]) -> float:
        """Euclidean distance from ``point`` to the polygon (0 inside) [m]."""
        if self.contains(point):
            return 0.0
        return float(np.linalg.norm(point - self.project(point)))

    def project(self, point: NDArray[np.float64]) -> NDArray[np.float64]:
        """The closest point of the polygon to ``point`` (itself if inside)."""
        if self.contains(point):
            return point
        return self.closest_boundary_point(point)

    def closest_boundary_point(self, point: NDArray[np.float64]) -> NDArray[np.float64]:
        """The closest point of the polygon's boundary to ``point`` (its projection if outside).

        Per edge: the point at ``s = clip((point - v) . e / |e|^2, 0, 1)`` along it, the
        nearest of those (the first of equals) in floats, each operation rounded as numpy's
        vectorised form of it rounds (``einsum`` and ``norm`` sum the two products in order).
        """
        x, y = point.tolist()
        best, best_distance = None, math.inf
        for vx, vy, ex, ey, length_sq in self._segments:
            s = ((x - vx) * ex + (y - vy) * ey) / length_sq
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            cx, cy = vx + s * ex, vy + s * ey
            dx, dy = cx - x, cy - y
            distance = math.sqrt(dx * dx + dy * dy)
            if best is None or distance < best_distance:
                best, best_distance = (cx, cy), distance
        return np.array(best)


def _segments(corners: list[list[float]]) -> list[tuple[float, float, float, float, float]]:
    """(vertex x, y, edge x, y, squared length) per edge of the polygon of ``corners`` (in
    order), in floats, for ``closest_boundary_point`` (a clipped demand asks every tick of a
    push recovery): as ``np.roll(v, -1) - v`` and ``einsum("ij,ij->i")`` of the edges round
    them (two squares added to a zero)."""
    return [
        (vx, vy, wx - vx, wy - vy, (wx - vx) * (wx - vx) + (wy - vy) * (wy - vy))
        for (vx, vy), (wx, wy) in zip(corners, corners[1:] + corners[:1], strict=True)
    ]


@functools.lru_cache(maxsize=1024)
def _hull_vertices(shape: tuple[int, ...], data: bytes) -> tuple[int, ...]:
    """``scipy.spatial.ConvexHull(points).vertices`` of the float64 points whose bytes are
    ``data``, remembered by those exact bits.

    Qhull answers the same points with the same vertices in the same order, at 50 us or more
    a call (several support changes a second of walking): every walk of a search or map
    stands on the same soles until its push, and one that takes no adjusted step on the same
    ones to its end.
    """
    return tuple(ConvexHull(np.frombuffer(data, dtype=np.float64).reshape(shape)).vertices.tolist())


class SoleSupport:
    """The support polygon of the soles on the ground at a plan's row, made again only when
    where they are changes (a re-plan after a footstep adjustment moves the swing foot, not the
    support: step timing re-plans every 2-3 ticks).

    Args:
        foot_length, foot_width: the soles' size kept inside [m].
    """

    def __init__(self, foot_length: float, foot_width: float) -> None:
        self._size = (foot_length, foot_width)
        self._key: tuple | None = None
        self._polygon: SupportPolygon | None = None
        # the plan, phase and swing side the polygon was last asked for
        self._plan = None
        self._phase, self._side = -1, 0

    def polygon(self, plan, row: int) -> SupportPolygon:
        """The soles on the ground at ``row`` of ``plan`` (a ``walker.planning.Plan``)."""
        side = plan.swing_side.item(row)
        phase = plan.phase.item(row)
        # Within one plan's phase the soles on the ground are the same rows for one swing side
        # (a stance sole is where the phase started, a landed one where it landed, both filled
        # from the phase's constants): the polygon of the last tick, without the key's bytes.
        if plan is self._plan and phase == self._phase and side == self._side:
            return self._polygon
        # The soles' exact bits (0.0 and -0.0 differ; a sole's height only ever makes the same
        # polygon again) and headings (equal headings make equal corners: +-0.0 both leave the
        # sole axis-aligned)
        key = (
            side,
            (plan.left_foot[row].tobytes(), plan.left_yaw.item(row)) if side != LEFT else None,
            (plan.right_foot[row].tobytes(), plan.right_yaw.item(row)) if side != -LEFT else None,
        )
        if key != self._key or self._polygon is None:
            left, right = plan.left_foot[row], plan.right_foot[row]
            feet = []
            if side != LEFT:
                feet.append(foot_corners(left[:2], *self._size, plan.left_yaw[row]))
            if side != -LEFT:
                feet.append(foot_corners(right[:2], *self._size, plan.right_yaw[row]))
            self._polygon = SupportPolygon.from_points(np.vstack(feet))
            self._key = key
        self._plan, self._phase, self._side = plan, phase, side
        return self._polygon
