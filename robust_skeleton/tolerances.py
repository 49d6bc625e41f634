"""Named tolerances: every threshold of the pipeline, built from the one robustness length eps
(a line passes through a vertex or an edge when it comes within eps of it), each with its reason."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """All thresholds for one eps (lengths unless said otherwise)."""

    eps: float

    # ---- numbers that do not scale with eps
    # a shadow ray passing within eps of a surface votes this much against 1 for a certain ray:
    # it breaks ties only, so that one graze cannot outvote a clear answer (classify)
    graze_vote: float = 1e-3
    # angular gap (radians) tolerated between the slices of a blocker fan around a graze: fans of
    # finely tessellated surfaces are thick (seed 5.5.7), and 3 degrees at a few eps from the ray
    # is far narrower than eps (raycast)
    fan_gap: float = 0.05
    # smallest |cos| between a receiver and the light used to widen the reach of a grazing
    # receiver (4 eps / cos grows without bound as a receiver turns edge-on) (skeleton)
    min_receiver_cos: float = 0.05
    # rounds of label propagation when merging points within eps; with pointer jumping the
    # rounds grow like log(chain length), so hitting this cap is an error (arrangement)
    merge_rounds: int = 64
    # rounds of handing a sun study's sliver cells a neighbour's state through other slivers
    # (one per sliver of the longest chain; slivers still without one are classified by rays)
    sliver_rounds: int = 16
    # cells of the classifier: pieces joined by smooth edges (no boundary runs along or across
    # them) share one state, except where rays graze (near a terminator, within eps the state
    # can still change); only pieces whose face is lit at more than this |cos| join a cell
    # (classify)
    cell_cos: float = 0.2
    # a cell of at least cell_min pieces is decided by max(cell_votes, size / cell_stride) of
    # its pieces' rays, all clear and agreeing; any other outcome leaves every piece its own
    # rays (classify)
    cell_min: int = 8
    cell_votes: int = 4
    cell_stride: int = 16
    # rounds of pruning dangling edges before tracing cycles; one round per edge of the longest
    # dangling chain, so hitting this cap is an error (arrangement)
    prune_rounds: int = 10000
    # rounds of growing the set of faces built again with bridges for their islands (each round
    # adds the faces across edges that a bridge split anew); past it every face is built again
    # (regions)
    rebuild_rounds: int = 4

    @property
    def planar(self) -> float:
        """A face deviating more than this from its mean plane is split into its triangles."""
        return 0.5 * self.eps

    @property
    def min_segment(self) -> float:
        """Shorter boundary segments cut nothing (their ends merge within eps anyway)."""
        return 0.5 * self.eps

    @property
    def free_offset(self) -> float:
        """An arc's ray is moved this far to the silhouette's free side, off the silhouette's own
        faces but well within eps of the line it stands for."""
        return 0.5 * self.eps

    @property
    def clip_margin(self) -> float:
        """The split sees constraints within this of their face's box only: what lies farther
        is outside the face, farther than merging points reaches."""
        return 16.0 * self.merge_points

    @property
    def merge_points(self) -> float:
        """Arrangement points closer than this become one: eps on each of two nearby segments."""
        return 2.0 * self.eps

    def receiver_reach(self, cos):
        """How far past a receiver's edge a segment end still concerns the face across it: a
        receiver at angle acos(cos) to the light stretches an eps of the node merge by 1/cos."""
        import numpy as np

        return 4.0 * self.eps / np.maximum(cos, self.min_receiver_cos)

    @property
    def collinear(self) -> float:
        """Boundary segments of one face whose ends all lie this close to one line, end to end or
        overlapping, are one segment (an arc cut at its nodes casts its pieces on one line):
        far below what the split resolves, far above rounding."""
        return 1e-6 * self.eps

    @property
    def flat_area(self) -> float:
        """Cycles and pieces with less area than this are numerically flat (rounding), not real."""
        return (1e-3 * self.eps) ** 2

    @property
    def coplanar(self) -> float:
        """A triangle with every corner this close to a face's plane lies in it: it never blocks
        that face's shadow rays, which meet the plane only where they start (the oracle's rule)."""
        return self.eps

    @property
    def edge_on(self) -> float:
        """A face whose extent seen along the sun (|cos| x diameter) is within this is seen
        edge-on as a receiver: it gets the light rays through silhouette crossings as
        boundaries, and the full vote (silhouettes still count it on its side beyond eps).
        Within eps only, a wall turned 1e-4 rad off the sun (2 to 4 eps over its width)
        stretched arcs' shadows and merged nodes' gaps by 1/cos across it, and its rays, running
        inside the eps band of its plane, grazed everything beside them."""
        return 4.0 * self.eps

    @property
    def near_surface(self) -> float:
        """Triangles within this distance of a graze point belong to its blocker fan."""
        return 2.0 * self.eps

    @property
    def short_arc(self) -> float:
        """An arc this short (between two nodes seen a few eps apart) has its receivers' probes
        too: its middle line passes within a few eps of the edges it was cut at (skeleton)."""
        return 4.0 * self.eps

    @property
    def ray_start(self) -> float:
        """Shadow rays are traced from this far along (a face does not shadow itself), so a
        blocker standing on a region's outline within this of a ray's start can be skipped: a
        ray counts as certain, or clear, only when it starts farther than this from that
        outline (classify)."""
        return self.eps

    @property
    def clear_ray(self) -> float:
        """A shadow ray that meets nothing is clear only when its start lies farther than this
        from its region's outline, seen along the ray; closer, a blocker's silhouette may pass
        within eps of it, unseen by Embree, which reports hits only (classify)."""
        return 2.0 * self.eps

    @property
    def march_step(self) -> float:
        """Step past a reported hit when Embree is asked for the next one along a ray."""
        return 0.25 * self.eps

    @property
    def weight_error(self) -> float:
        """Corner weights that put a point farther than this from its split position are wrong."""
        return self.eps

    def area_slack(self, perimeter):
        """What moving a face's points by eps can change in its area: eps x perimeter."""
        return self.eps * perimeter

    @property
    def fallback_min_area(self) -> float:
        """Fallback cells with less area than eps x eps are slivers of the cutting lines."""
        return self.eps * self.eps
