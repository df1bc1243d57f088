"""Contact synthesis (report chapter 2 with the finger-to-face search of 6.2.1) (layer: core).

For a target object: its faces' exposed areas; every finger-to-face mapping
(left, right, thumb; two fingers may share a face), weeded and ranked; for each,
the candidate grasp planes (orientation and both approach offsets), the contact
edges on the object grown by the fingertip radius, the focus point and the
contact points and regions.  Every candidate returned has passed the independent
equilibrium certificate.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from ..errors import InvalidRequestError
from ..geometry import cross3
from ..polyhedron import _plane_basis
from ..world import Scene
from .certificate import certify
from .exposure import FaceExposure, face_exposures
from .grasp_plane import Leeway, candidate_orientations, effective_friction
from .planar import (
    Edge,
    concave_pair,
    contact_interval,
    focus_concave_approx,
    focus_convex_approx,
    focus_exact,
    force_direction,
    nearly_parallel_contacts,
    parallel_deviation,
    sizes_at,
)

FINGER_ORDER = ("left", "right", "thumb")


@dataclass
class SynthesisConfig:
    """Tunables of the contact synthesizer (SI units)."""

    per_family: int = 4  # representative planes of a family (the report: 4 to 8)
    nearly_parallel_deg: float = 20.0  # force lines within this of their best fit: focus at infinity
    nominal_depth: float = 0.015  # m, grasp plane this far in from the approach end of the offset range
    min_exposed_area: float | None = None  # m^2; default (2 r)^2, a fingertip's footprint
    max_candidates: int = 24
    certificate_margin: float = 0.9  # equilibrium forces must lie in cones of this times mu


@dataclass
class ContactCandidate:
    """One stable fingertip grasp of the target.

    Arrays are in the world frame, one row per finger (left, right, thumb):
    ``points`` surface contact points (3, 3); ``centres`` fingertip centres (3, 3),
    on the object grown by the fingertip radius and in the grasp plane;
    ``normals`` inward unit surface normals (3, 3); ``regions`` the contact region of
    each fingertip centre as a segment (3, 2, 3); ``region_sizes`` (3,) m;
    ``eff_friction`` (3,).  The grasp plane is ``plane_normal . x = plane_offset``;
    ``approach_from`` (3,) is the unit vector from the plane towards the palm.
    ``focus`` (3,) is the focus point, or None when it is at infinity and the
    forces run along ``force_direction`` (3,).
    """

    object_id: str
    faces: tuple[int, int, int]
    cls: str
    method: str
    orientation: str
    plane_normal: np.ndarray
    plane_offset: float
    approach_from: np.ndarray
    focus: np.ndarray | None
    force_direction: np.ndarray | None
    points: np.ndarray
    centres: np.ndarray
    normals: np.ndarray
    regions: np.ndarray
    region_sizes: np.ndarray
    eff_friction: np.ndarray
    leeway: float
    leeway_axis: np.ndarray
    approx_smallest: float | None = None
    exact_smallest: float | None = None
    epsilon: float = 0.0
    residual: float = float("nan")
    certified: bool = False
    priority: int = 1  # 0: a preferred configuration with its focus at infinity (6.2.1)
    leeway_curve: Leeway | None = field(default=None, repr=False)

    @property
    def smallest_region(self) -> float:
        return float(self.region_sizes.min())

    @property
    def smallest_friction(self) -> float:
        return float(self.eff_friction.min())

    def rank_key(self) -> tuple:
        """Preferred configurations first (6.2.1), then the largest smallest region,
        then approaches from above (the table is below)."""
        return (self.priority, -round(self.smallest_region, 6), -float(self.approach_from[2]))


@dataclass
class SynthesisResult:
    object_id: str
    candidates: list[ContactCandidate]
    exposures: list[FaceExposure]
    mappings_considered: int = 0
    weeded: dict[str, int] = field(default_factory=dict)
    dropped_by_certificate: int = 0
    reason: str = ""
    seconds: float = 0.0

    def weed(self, why: str) -> None:
        self.weeded[why] = self.weeded.get(why, 0) + 1


def opposition_margins(N: np.ndarray) -> np.ndarray:
    """:func:`opposition_margin` for a batch of normal triples (M, 3, 3), vectorised; (M,)."""
    cands = [N[:, k] for k in range(3)]
    for i in range(3):
        for j in range(i + 1, 3):
            s = N[:, i] + N[:, j]
            n = np.linalg.norm(s, axis=1, keepdims=True)
            cands.append(np.where(n > 1e-12, s / np.maximum(n, 1e-12), N[:, i]))
    det = np.linalg.det(N)
    ok = np.abs(det) > 1e-12
    w = np.zeros((len(N), 3))
    if ok.any():
        w[ok] = np.linalg.solve(N[ok], np.ones((int(ok.sum()), 3, 1)))[..., 0]
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-12)
    cands += [np.where(ok[:, None], w, N[:, 0]), np.where(ok[:, None], -w, N[:, 0])]
    W = np.stack(cands, axis=1)  # (M, C, 3)
    values = np.einsum("mik,mck->mci", N, W).min(axis=2)  # (M, C)
    return values.max(axis=1)


def opposition_margin(normals: np.ndarray) -> float:
    """max over unit w of min_i n_i . w: how far the outward normals lie inside one half-space.

    If it exceeds sin(atan mu) no forces inside the friction cones can sum to zero.
    The optimum of this smallest-enclosing-cap problem is equidistant from one, two
    or three of the normals, so those candidates suffice.
    """
    N = np.asarray(normals, float)
    cands = [n for n in N]
    for i in range(3):
        for j in range(i + 1, 3):
            s = N[i] + N[j]
            if np.linalg.norm(s) > 1e-12:
                cands.append(s / np.linalg.norm(s))
    if abs(np.linalg.det(N)) > 1e-12:
        w = np.linalg.solve(N, np.ones(3))
        cands += [w / np.linalg.norm(w), -w / np.linalg.norm(w)]
    return float(max(min(N @ w) for w in cands))


class _PlaneFrame:
    """2-D coordinates in a grasp plane: origin (3,), basis e1, e2 (3,)."""

    def __init__(self, a: np.ndarray, offset: float, through: np.ndarray):
        self.a = a
        self.origin = through + (offset - float(a @ through)) * a
        self.e1, self.e2 = _plane_basis(a)

    def to_2d(self, x: np.ndarray) -> np.ndarray:
        d = np.asarray(x) - self.origin
        return np.array([d @ self.e1, d @ self.e2])

    def vec_2d(self, v: np.ndarray) -> np.ndarray:
        return np.array([v @ self.e1, v @ self.e2])

    def to_3d(self, p: np.ndarray) -> np.ndarray:
        return self.origin + p[0] * self.e1 + p[1] * self.e2

    def vec_3d(self, v: np.ndarray) -> np.ndarray:
        return v[0] * self.e1 + v[1] * self.e2


def _contact_edge(face: FaceExposure, frame: _PlaneFrame, radius: float, mu_eff: float) -> Edge | None:
    """Cross-section of the grown face (the face moved out by ``radius``) with the grasp plane."""
    a, n = frame.a, face.normal
    t3 = cross3(a, n)
    sin2 = float(t3 @ t3)
    if sin2 < 1e-18:
        return None  # the plane is parallel to the face
    t3 /= math.sqrt(sin2)
    # The point of the line a.x = c, n.x = d nearest the origin.
    c, d, an = float(a @ frame.origin), face.offset + radius, float(a @ n)
    x0 = ((c - d * an) * a + (d - c * an) * n) / sin2
    # Move onto the face itself to cut its exposed region, then back out.
    q0 = face.to_2d((x0 - radius * n)[None])[0]
    dq = np.array([t3 @ face.u, t3 @ face.v])
    segs = face.cut_line(q0, dq / np.linalg.norm(dq))
    if not segs:
        return None
    m3 = n - (n @ a) * a
    m2 = frame.vec_2d(m3 / np.linalg.norm(m3))
    t2 = frame.vec_2d(t3)
    return Edge(frame.to_2d(x0), t2 / np.linalg.norm(t2), m2 / np.linalg.norm(m2), np.array(segs), mu_eff)


def _single(edges: list[Edge]) -> int:
    """The finger opposing the other two: its normal agrees least with the others'."""
    score = [sum(edges[i].m @ edges[j].m for j in range(3) if j != i) for i in range(3)]
    return int(np.argmin(score))


def _solve_plane(edges: list[Edge], rank: int, cfg: SynthesisConfig, bound: float):
    """(class, method, focus2d | None, g2d | None, intervals, approx_smallest, exact_smallest) or None."""
    single = _single(edges)
    g = force_direction(edges, single)
    dev = parallel_deviation(edges, single, g)
    if rank == 1 or dev.max() <= math.radians(cfg.nearly_parallel_deg):
        cls = "parallel" if rank == 1 else "nearly_parallel"
        sol = nearly_parallel_contacts(edges, single)
        if sol is not None and sol.smallest > 0:
            return cls, "infinity", None, sol.g, sol.intervals, None, None
    else:
        pair = concave_pair(edges)
        cls = "concave" if pair else "convex"
    approx = focus_convex_approx(edges) if cls != "concave" else focus_concave_approx(edges, pair)
    approx_smallest = float(sizes_at(edges, approx).min()) if approx is not None else 0.0
    exact = focus_exact(edges, bound)
    if exact is None or exact[1] <= 1e-9:
        return None
    f, exact_smallest = exact
    intervals = [contact_interval(e, f) for e in edges]
    return cls, "exact", f, None, intervals, approx_smallest, exact_smallest


@dataclass
class _Context:
    solid: object
    exposures: list[FaceExposure]
    r: float
    mu: float
    cfg: SynthesisConfig
    centroid: np.ndarray
    object_id: str = ""

    def __post_init__(self):
        self.radius = float(np.linalg.norm(self.solid.vertices - self.centroid, axis=1).max())


def _diameter(face: FaceExposure) -> float:
    """Largest distance between two points of the face's exposed region, m (0 if none)."""
    rings = face.rings()
    if not rings:
        return 0.0
    P = np.vstack(rings)
    return float(np.sqrt(((P[:, None, :] - P[None, :, :]) ** 2).sum(-1)).max())


def _preferred_mapping(N: np.ndarray, cfg: SynthesisConfig) -> bool:
    """Two opposing nearly parallel faces, or two nearly parallel faces opposing a third (6.2.1)."""
    score = [sum(N[i] @ N[j] for j in range(3) if j != i) for i in range(3)]
    single = int(np.argmin(score))
    signed = np.array([N[i] if i != single else -N[i] for i in range(3)])
    g = signed.sum(axis=0)
    g /= np.linalg.norm(g)
    return bool(np.max(np.degrees(np.arccos(np.clip(signed @ g, -1, 1)))) <= cfg.nearly_parallel_deg)


def _mapping_candidates(mapping, priority: int, ctx: _Context, out: list, planes=None, sides=(1.0, -1.0)) -> bool:
    """Append the candidates of one finger-to-face mapping to ``out``; whether there were any.

    ``planes`` replaces the candidate orientations by the given (normal, label) pairs.
    """
    solid, exposures, r, mu, cfg = ctx.solid, ctx.exposures, ctx.r, ctx.mu, ctx.cfg
    N = solid.normals[list(mapping)]
    rank, orientations, lw = candidate_orientations(mu, N, cfg.per_family)
    if planes is not None:
        orientations = planes
    alpha_best, leeway_best = lw.best
    found = False
    for a, label in orientations:
        mu_eff = effective_friction(mu, N, a)
        if mu_eff.min() <= 1e-9:
            continue
        ranges = []
        for i, f in enumerate(mapping):
            V = exposures[f].to_3d(np.vstack(exposures[f].rings())) + r * N[i]
            h = V @ a
            ranges.append((h.min(), h.max()))
        lo, hi = max(x for x, _ in ranges), min(y for _, y in ranges)
        if hi - lo < 1e-4:
            continue
        for side in sides:
            depth = min(cfg.nominal_depth, (hi - lo) / 2)
            offset = hi - depth if side > 0 else lo + depth
            frame = _PlaneFrame(a, offset, ctx.centroid)
            edges = [_contact_edge(exposures[f], frame, r, float(mu_eff[i])) for i, f in enumerate(mapping)]
            if any(e is None for e in edges):
                continue
            sol = _solve_plane(edges, rank, cfg, bound=20 * ctx.radius + 1.0)
            if sol is None:
                continue
            cls, method, f2, g2, intervals, approx_s, exact_s = sol
            regions = np.array([[frame.to_3d(e.point(lo_)), frame.to_3d(e.point(hi_))]
                                for e, (lo_, hi_) in zip(edges, intervals)])
            sizes = np.linalg.norm(regions[:, 1] - regions[:, 0], axis=1)
            if sizes.min() <= 1e-6:
                continue
            centres = regions.mean(axis=1)
            out.append(ContactCandidate(
                ctx.object_id, tuple(mapping), cls, method, label, a.copy(), float(offset), side * a,
                None if f2 is None else frame.to_3d(f2), None if g2 is None else frame.vec_3d(g2),
                centres - r * N, centres, -N.copy(), regions, sizes, mu_eff.copy(),
                float(leeway_best), lw.axis(alpha_best), approx_s, exact_s,
                priority=priority if method == "infinity" else 1, leeway_curve=lw))
            found = True
    return found


def _relabelled_candidates(mapping, priority: int, ctx: _Context, out: list, solved: dict) -> bool:
    """Candidates of ``mapping``, solving each set of faces once.

    Stability depends on where the contacts are, not on which finger makes them, so
    the mappings (A, A, B), (A, B, A) and (B, A, A) share one solution with its rows
    relabelled.
    """
    order = sorted(range(3), key=lambda i: (mapping[i], i))
    canonical = tuple(mapping[i] for i in order)
    if canonical not in solved:
        found: list[ContactCandidate] = []
        _mapping_candidates(canonical, priority, ctx, found)
        solved[canonical] = found
    # row i of the relabelled candidate is row slot[i] of the canonical one
    slot = [0] * 3
    for k, i in enumerate(order):
        slot[i] = k
    for c in solved[canonical]:
        out.append(dataclasses.replace(
            c, faces=tuple(mapping), points=c.points[slot], centres=c.centres[slot], normals=c.normals[slot],
            regions=c.regions[slot], region_sizes=c.region_sizes[slot], eff_friction=c.eff_friction[slot]))
    return bool(solved[canonical])


def contacts_in_plane(scene: Scene, object_id: str, fingertip_radius: float, faces, plane_normal: np.ndarray,
                      approach_from: np.ndarray, config: SynthesisConfig | None = None) -> ContactCandidate | None:
    """The certified candidate of one mapping in one given plane orientation, approached from
    the side of ``approach_from``, or None (report 3.4: contacts in an adjusted grasp plane)."""
    cfg = config or SynthesisConfig()
    target = scene.object(object_id)
    others = [o.solid for o in scene.objects if o.id != object_id]
    exposures = face_exposures(target.solid, others, fingertip_radius)
    ctx = _Context(target.solid, exposures, fingertip_radius, scene.friction, cfg, target.solid.centroid(), object_id)
    a = np.asarray(plane_normal, float) / np.linalg.norm(plane_normal)
    side = 1.0 if a @ approach_from >= 0 else -1.0
    found: list[ContactCandidate] = []
    _mapping_candidates(tuple(faces), 1, ctx, found, planes=[(a, "adjusted")], sides=(side,))
    for cand in found:
        cert = certify(cand.points, cand.normals, scene.friction, ctx.centroid, ctx.radius, cfg.certificate_margin)
        cand.epsilon, cand.residual, cand.certified = cert.epsilon, cert.residual, cert.equilibrium
        if cert.equilibrium:
            return cand
    return None


def synthesize(scene: Scene, object_id: str, fingertip_radius: float, faces=None,
               config: SynthesisConfig | None = None) -> SynthesisResult:
    """Ranked stable contact candidates for ``object_id``.

    ``faces``: three face indices (left, right, thumb) or None to enumerate.
    Raises InvalidRequestError for an unknown object or face index; a request that
    cannot succeed (no friction, faces that cannot oppose) gives an empty result
    with the reason.
    """
    t0 = time.perf_counter()
    cfg = config or SynthesisConfig()
    if object_id not in scene.object_ids:
        raise InvalidRequestError(f"no object '{object_id}' in scene '{scene.name}' (objects: {', '.join(scene.object_ids)})")
    target = scene.object(object_id)
    solid = target.solid
    nf = len(solid.faces)
    if faces is not None:
        faces = tuple(int(f) for f in faces)
        if len(faces) != 3:
            raise InvalidRequestError(f"give three face indices (left, right, thumb), got {len(faces)}")
        bad = [f for f in faces if not 0 <= f < nf]
        if bad:
            raise InvalidRequestError(f"face index {bad[0]} out of range: object '{object_id}' has faces 0..{nf - 1}")
    others = [o.solid for o in scene.objects if o.id != object_id]
    r = fingertip_radius
    exposures = face_exposures(solid, others, r)
    result = SynthesisResult(object_id, [], exposures)
    mu = scene.friction
    if mu <= 0:
        result.reason = "friction is zero: hard fingertip contacts need friction for a non-marginal equilibrium"
        result.seconds = time.perf_counter() - t0
        return result
    min_area = cfg.min_exposed_area if cfg.min_exposed_area is not None else (2 * r) ** 2
    if faces is not None:
        mappings = [faces]
        for f in set(faces):
            if exposures[f].exposed_area < min_area:
                result.reason = (f"face {f} of '{object_id}' has {exposures[f].exposed_area * 1e4:.2f} cm^2 a fingertip can "
                                 f"reach (needs {min_area * 1e4:.2f} cm^2)")
                result.seconds = time.perf_counter() - t0
                return result
    else:
        usable = [f for f in range(nf) if exposures[f].exposed_area >= min_area]
        mappings = [m for m in product(usable, repeat=3) if len(set(m)) > 1]
        result.weeded["face with too little exposed area"] = nf - len(usable)
    friction_sine = mu / math.sqrt(1 + mu * mu)
    ctx = _Context(solid, exposures, r, mu, cfg, solid.centroid(), object_id)
    preferred, others_m = [], []
    # Opposition depends on the set of faces, not on which finger is on which: one value per set.
    sets = sorted({tuple(sorted(m)) for m in mappings})
    margin = dict(zip(sets, opposition_margins(solid.normals[np.array(sets, dtype=int).reshape(-1, 3)]))) if sets else {}
    pref = {k: _preferred_mapping(solid.normals[list(k)], cfg) for k, v in margin.items() if v < friction_sine}
    for mapping in mappings:
        result.mappings_considered += 1
        key = tuple(sorted(mapping))
        if margin[key] >= friction_sine:
            result.weed("faces cannot oppose (normals within one half-space past the friction angle)")
            continue
        (preferred if pref[key] else others_m).append(mapping)
    # Preferred mappings (6.2.1) rank above all others; within a group, mappings are
    # solved in order of an upper bound on their smallest region (no region exceeds
    # the diameter of its face, shared between the fingers on it), and solving stops
    # once that bound falls below the worst of the candidates already kept: the
    # ranking is the same as if every mapping had been solved.
    certificates: dict = {}
    diameters = [_diameter(e) for e in exposures]

    def certified(cand: ContactCandidate) -> bool:
        # Candidates that differ only in which finger takes which contact share one
        # certificate: it depends on the set of contacts, not on their labels.
        if np.isnan(cand.residual):
            key = tuple(sorted(tuple(np.round(np.r_[p, n], 9)) for p, n in zip(cand.points, cand.normals)))
            if key not in certificates:
                certificates[key] = certify(cand.points, cand.normals, mu, ctx.centroid, ctx.radius, cfg.certificate_margin)
            cert = certificates[key]
            cand.epsilon, cand.residual, cand.certified = cert.epsilon, cert.residual, cert.equilibrium
            if not cand.certified:
                result.dropped_by_certificate += 1
        return cand.certified

    kept: list[ContactCandidate] = []
    solved: dict = {}
    for group, priority in ((preferred, 0), (others_m, 1)):
        need = cfg.max_candidates - len(kept)
        if need <= 0:
            break
        bound = {m: min(diameters[f] / m.count(f) for f in m) for m in group}
        todo = sorted(group, key=lambda m: -bound[m])
        pool: list[ContactCandidate] = []  # solved, not yet refused by the certificate
        while True:
            # Solve mappings until the bound of the next is below the need-th best so far.
            while todo:
                if len(pool) >= need:
                    pool.sort(key=ContactCandidate.rank_key)
                    if bound[todo[0]] < pool[need - 1].smallest_region - 1e-12:
                        break
                mapping = todo.pop(0)
                if not _relabelled_candidates(mapping, priority, ctx, pool, solved):
                    result.weed("no grasp plane cuts all three faces with contact segments")
            pool.sort(key=ContactCandidate.rank_key)
            # Certify in rank order; a refusal frees a place, which may need more solving.
            before = len(pool)
            ok, k = [], 0
            while len(ok) < need and k < len(pool):
                if certified(pool[k]):
                    ok.append(pool[k])
                k += 1
            pool = [c for c in pool if c.certified or np.isnan(c.residual)]
            if len(ok) >= need or not todo or len(pool) == before:
                break
        kept.extend(ok[:need])
    result.candidates = sorted(kept, key=ContactCandidate.rank_key)
    if not result.candidates and not result.reason:
        if faces is not None and result.weeded:
            result.reason = next(iter(result.weeded))
        else:
            result.reason = "no finger-to-face mapping gives contact segments that pass the equilibrium certificate"
    result.seconds = time.perf_counter() - t0
    return result
