"""Lights as skeleton generators: the sun fixes the line direction, a point lamp fixes a point.

:class:`Light` is what the pipeline asks of a light; :data:`LIGHTS` maps Blender's light types to
the classes that implement it, the one list the operator, the job, the panel and
``compute_shadows`` read (a spot lamp would be one more class here and one more entry there)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from . import _util as U
from .tolerances import Tolerances


def _closest_on_edge(G, dirs, A, B):
    """Parameter t on edge AB closest to the line G + s dirs, and the distance between the lines."""
    u = dirs
    v = B - A
    w0 = G - A
    a = U.rowdot(u, u)
    b = U.rowdot(u, v)
    c = U.rowdot(v, v)
    d = U.rowdot(u, w0)
    e = U.rowdot(v, w0)
    den = a * c - b * b
    ok = den > 1e-12 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (b * e - c * d) / den
        t = (a * e - b * d) / den
    p1 = G + u * np.where(ok, s, 0)[:, None]
    p2 = A + v * np.where(ok, t, 0)[:, None]
    dist = np.where(ok, U.norm(p1 - p2), np.inf)
    return np.where(ok, t, np.nan), dist


@runtime_checkable
class Light(Protocol):
    """What the pipeline asks of a light, for arrays of points P (n,3) and so on."""

    blender_type: ClassVar[str]  # Blender's light type ("SUN", "POINT")
    label: ClassVar[str]  # for messages ("sun", "point lamp")

    @classmethod
    def from_matrix(cls, M: np.ndarray) -> Light:
        """The light of a Blender light object with world matrix M (4,4)."""
        ...

    def travel(self, P: np.ndarray) -> np.ndarray:
        """Unit direction the light travels at each point (n,3)."""
        ...

    def distance(self, P: np.ndarray) -> np.ndarray:
        """Distance from each point back to the light along the ray (inf for a sun)."""
        ...

    def plane_side(self, normals: np.ndarray, points: np.ndarray) -> np.ndarray:
        """n . travel for planes (normal, point), up to a positive factor: the light sees the
        side the normal points to when negative."""
        ...

    def wedge_normals(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Normal of the plane holding all light rays that meet segment ab."""
        ...

    def generator_equations(self) -> np.ndarray:
        """Linear Pluecker equations of the light's line set (the light as a generator, 5.3)."""
        ...

    def generator_equations_normalized(self, center: np.ndarray, scale: float) -> np.ndarray:
        """The same equations in coordinates centred on ``center`` and scaled by ``scale``."""
        ...

    def edge_on(self, normals: np.ndarray, points: np.ndarray, diam: np.ndarray, eps: float,
                wide: bool = False) -> np.ndarray:
        """Planes (normal, point; faces of diameter diam) that the light sees edge-on, within eps.
        ``wide``: within the wider ``Tolerances.edge_on`` where the light's geometry allows it
        (the sun: a face's extent seen along it), for a receiver's boundaries and votes."""
        ...

    def same_ray(self, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """Whether P and Q lie on the same side of the light on their common line (always for a sun)."""
        ...

    def project_to_edge(self, G: np.ndarray, A: np.ndarray, B: np.ndarray):
        """Parameter on AB met by the light line through G (nan if none), and that line's distance
        to AB."""
        ...

    def near_edge_lines(self, G: np.ndarray, A: np.ndarray, B: np.ndarray, wedge: np.ndarray,
                        eps: float) -> np.ndarray:
        """A cheap superset of the points G whose light line may pass within eps of line AB
        (``wedge``: its wedge normals), to be decided by :meth:`project_to_edge`."""
        ...

    def chart_segments(self, p0: np.ndarray, p1: np.ndarray, eps: float):
        """Segments p0p1 in the 2-D charts of direction space (a plane for a sun, a cube map for a
        lamp): (segment index, (chart, start), (chart, end), padding) per chart piece."""
        ...


@dataclass(frozen=True)
class Sun:
    """A directional light. ``direction`` is the way the light travels (Blender: the sun's local -Z)."""

    direction: tuple[float, float, float]
    blender_type: ClassVar[str] = "SUN"
    label: ClassVar[str] = "sun"

    @classmethod
    def from_matrix(cls, M: np.ndarray) -> Sun:
        """A Blender sun shines along its local -Z."""
        d = -np.asarray(M, dtype=np.float64)[:3, 2]
        return cls(tuple(d / np.linalg.norm(d)))

    def __post_init__(self):
        d = np.asarray(self.direction, dtype=np.float64).reshape(-1)
        if d.shape != (3,) or not np.isfinite(d).all():
            raise ValueError(f"Sun direction must be 3 finite numbers, got {self.direction!r}")
        if np.linalg.norm(d) < 1e-12:
            raise ValueError("Sun direction is zero: give the way the light travels, e.g. (0, 0, -1)")

    @property
    def d(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=np.float64)
        return d / np.linalg.norm(d)

    def travel(self, P: np.ndarray) -> np.ndarray:
        """Unit direction in which light travels at points P."""
        return np.broadcast_to(self.d, P.shape).copy()

    def distance(self, P: np.ndarray) -> np.ndarray:
        """Distance from P back to the light along the ray (inf for the sun)."""
        return np.full(len(P), np.inf)

    def plane_side(self, normals: np.ndarray, points: np.ndarray) -> np.ndarray:
        """n . travel for planes (normal, point): the light sees the front when negative."""
        return normals @ self.d

    def wedge_normals(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Normal of the plane holding all light rays that meet segment ab."""
        return U.cross(b - a, self.d)

    def generator_equations(self) -> np.ndarray:
        """Linear Pluecker equations of the light's line set (2 rows: the direction is fixed)."""
        from .predicates import direction_equations

        return direction_equations(self.d)

    def edge_on(self, normals, points, diam, eps, wide=False):
        """Faces that the light sees edge-on: their extent seen along the light, |cos| x
        diameter, is within eps (``wide``: within ``Tolerances.edge_on``)."""
        return np.abs(normals @ self.d) * diam <= (Tolerances(eps).edge_on if wide else eps)

    def generator_equations_normalized(self, center, scale):
        return self.generator_equations()

    def same_ray(self, P, Q):
        return np.ones(len(P), dtype=bool)

    def project_to_edge(self, G, A, B):
        """Parameter on AB met by the light line through G, and that line's distance to AB."""
        return _closest_on_edge(G, self.travel(G), A, B)

    def near_edge_lines(self, G, A, B, wedge, eps):
        """The light line through G and line AB are parallel to the wedge plane of AB: their
        distance is G's distance to that plane (a rounding margin keeps every point that
        :meth:`project_to_edge` finds within eps; an edge seen end-on keeps every point)."""
        h = np.abs(U.rowdot(wedge, G - A))
        n = U.norm(wedge)
        return h <= (eps * (1 + 1e-6) + 1e-12 * U.norm(G - A)) * n

    def chart_segments(self, p0, p1, eps):
        """Segments seen from the light in 2-D charts: (segment index, (chart, start), (chart, end),
        pad). For the sun: one chart, the plane orthogonal to the direction."""
        ax, ay = U.orthonormal_axes(self.d[None, :])
        B = np.stack([ax[0], ay[0]], axis=1)
        n = len(p0)
        z = np.zeros(n, dtype=np.int64)
        return np.arange(n), (z, p0 @ B), (z, p1 @ B), np.full(n, eps)


@dataclass(frozen=True)
class PointLight:
    """A point lamp at ``position``: a vertex that belongs to no face and never blocks."""

    position: tuple[float, float, float]
    blender_type: ClassVar[str] = "POINT"
    label: ClassVar[str] = "point lamp"

    @classmethod
    def from_matrix(cls, M: np.ndarray) -> PointLight:
        """A Blender point lamp sits at its object's origin."""
        return cls(tuple(np.asarray(M, dtype=np.float64)[:3, 3]))

    def __post_init__(self):
        p = np.asarray(self.position, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f"PointLight position must be 3 finite numbers, got {self.position!r}")

    @property
    def p(self) -> np.ndarray:
        return np.asarray(self.position, dtype=np.float64)

    def travel(self, P: np.ndarray) -> np.ndarray:
        return U.normalize(P - self.p)

    def distance(self, P: np.ndarray) -> np.ndarray:
        return U.norm(P - self.p)

    def plane_side(self, normals: np.ndarray, points: np.ndarray) -> np.ndarray:
        return U.rowdot(normals, points - self.p)

    def wedge_normals(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return U.cross(a - self.p, b - self.p)

    def generator_equations(self) -> np.ndarray:
        from .predicates import point_equations

        return point_equations(self.p)

    def edge_on(self, normals, points, diam, eps, wide=False):
        return np.abs(U.rowdot(normals, points - self.p)) <= eps

    def generator_equations_normalized(self, center, scale):
        from .predicates import point_equations

        return point_equations((self.p - center) / scale)

    def same_ray(self, P, Q):
        return U.rowdot(P - self.p, Q - self.p) > 0

    def project_to_edge(self, G, A, B):
        return _closest_on_edge(G, G - self.p, A, B)

    def near_edge_lines(self, G, A, B, wedge, eps):
        """The lamp's line through G meets the wedge plane of AB (which holds the lamp) at the
        lamp only. Where it passes within eps of line AB, it is at least r - eps from the lamp
        (r: the lamp's distance to line AB) and within eps of the plane, so G lies within
        eps |G - lamp| / (r - eps) of the plane (a rounding margin keeps every point that
        :meth:`project_to_edge` finds within eps; an edge passing within 2 eps of the lamp keeps
        every point)."""
        g = G - self.p
        dg = U.norm(g)
        wn = U.norm(wedge)
        r = wn / np.maximum(U.norm(B - A), 1e-300)
        h = np.abs(U.rowdot(wedge, g))
        reach = eps * (1 + 1e-6) * dg / np.maximum(r - eps, 1e-300) + 1e-12 * (dg + U.norm(A - self.p))
        return (h <= reach * wn) | (r <= 2 * eps)

    def chart_segments(self, p0, p1, eps):
        """Segments seen from the lamp on the six faces of a cube around it (gnomonic charts, in
        which segments stay segments). A segment is clipped to each face's pyramid it enters."""
        a0 = p0 - self.p
        a1 = p1 - self.p
        idx, ch, c0, c1, pad = [], [], [], [], []
        r = np.minimum(U.norm(a0), U.norm(a1))
        for k in range(3):
            o1, o2 = (k + 1) % 3, (k + 2) % 3
            for sgn in (1.0, -1.0):
                # constraints c(t) = c0 + t (c1 - c0) >= 0 (slightly widened for robustness)
                cfuns = (
                    lambda x: sgn * x[:, k] - x[:, o1],
                    lambda x: sgn * x[:, k] + x[:, o1],
                    lambda x: sgn * x[:, k] - x[:, o2],
                    lambda x: sgn * x[:, k] + x[:, o2],
                )
                vs = [(cfun(a0) + 1e-9 * r, cfun(a1) + 1e-9 * r) for cfun in cfuns]
                # a constraint below 0 at both ends leaves no part of the segment in this face's
                # pyramid: only the others are clipped (the same parameters as clipping them all)
                cand = np.flatnonzero(~np.any([(v0 < 0) & (v1 < 0) for v0, v1 in vs], axis=0))
                lo = np.zeros(len(cand))
                hi = np.ones(len(cand))
                for v0, v1 in vs:
                    v0, v1 = v0[cand], v1[cand]
                    dv = v1 - v0
                    with np.errstate(divide="ignore", invalid="ignore"):
                        tc = -v0 / dv
                    up = dv > 0
                    dn = dv < 0
                    lo = np.where(up, np.maximum(lo, tc), lo)
                    hi = np.where(dn, np.minimum(hi, tc), hi)
                    hi = np.where((dv == 0) & (v0 < 0), -1.0, hi)
                ok = hi >= lo
                sel, lo, hi = cand[ok], lo[ok], hi[ok]
                if sel.size == 0:
                    continue
                q0 = a0[sel] + (a1[sel] - a0[sel]) * lo[:, None]
                q1 = a0[sel] + (a1[sel] - a0[sel]) * hi[:, None]
                w0 = np.maximum(sgn * q0[:, k], 1e-300)
                w1 = np.maximum(sgn * q1[:, k], 1e-300)
                good = (sgn * q0[:, k] > 0) & (sgn * q1[:, k] > 0)
                sel, q0, q1, w0, w1 = sel[good], q0[good], q1[good], w0[good], w1[good]
                idx.append(sel)
                ch.append(np.full(len(sel), 2 * k + (sgn < 0), dtype=np.int64))
                c0.append(np.stack([q0[:, o1] / w0, q0[:, o2] / w0], axis=1))
                c1.append(np.stack([q1[:, o1] / w1, q1[:, o2] / w1], axis=1))
                pad.append(np.minimum(4 * eps / np.maximum(np.minimum(w0, w1), 1e-300), 0.5))
        if not idx:
            z = np.zeros(0, dtype=np.int64)
            e2 = np.zeros((0, 2))
            return z, (z, e2), (z, e2), np.zeros(0)
        ch = np.concatenate(ch)
        return np.concatenate(idx), (ch, np.concatenate(c0)), (ch, np.concatenate(c1)), np.concatenate(pad)


# Blender light type -> the class implementing Light for it: the one list of supported lights
LIGHTS: dict[str, type[Light]] = {cls.blender_type: cls for cls in (Sun, PointLight)}
