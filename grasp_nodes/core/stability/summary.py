"""Plain-data views of contact candidates for JSON and printing (layer: core)."""

from __future__ import annotations

import math

import numpy as np

from ..types import ContactCandidate
from .synthesizer import FINGER_ORDER, SynthesisResult


def _l(a) -> list:
    return np.round(np.asarray(a, dtype=float), 9).tolist()


def candidate_to_dict(c: ContactCandidate) -> dict:
    """Every field a user or a later stage needs, SI units, world frame, inward normals."""
    return {
        "fingers": list(FINGER_ORDER),
        "faces": list(c.faces),
        "grasp_class": c.grasp_class,
        "method": c.method,
        "orientation": c.orientation,
        "plane": {"normal": _l(c.plane_normal), "offset": round(c.plane_offset, 9)},
        "approach_from": _l(c.approach_from),
        "focus": None if c.focus is None else _l(c.focus),
        "force_direction": None if c.force_direction is None else _l(c.force_direction),
        "points": _l(c.points),
        "centres": _l(c.centres),
        "normals": _l(c.normals),
        "regions": _l(c.regions),
        "region_sizes": _l(c.region_sizes),
        "smallest_region": round(c.smallest_region, 9),
        "effective_friction": _l(c.effective_friction),
        "leeway_deg": round(math.degrees(c.leeway), 6),
        "leeway_axis": _l(c.leeway_axis),
        "epsilon": round(c.epsilon, 9),
        "approx_smallest": None if c.approx_smallest is None else round(c.approx_smallest, 9),
        "exact_smallest": None if c.exact_smallest is None else round(c.exact_smallest, 9),
    }


def result_to_dict(result: SynthesisResult, scene_name: str, friction: float, fingertip_radius: float) -> dict:
    return {
        "scene": scene_name,
        "object": result.object_id,
        "friction": friction,
        "fingertip_radius": fingertip_radius,
        "mappings_considered": result.mappings_considered,
        "weeded": result.weeded,
        "dropped_by_certificate": result.dropped_by_certificate,
        "reason": result.reason,
        "seconds": round(result.seconds, 6),
        "faces": [{"index": e.index, "normal": _l(e.normal), "area": round(e.area, 9),
                   "exposed_area": round(e.exposed_area, 9)} for e in result.exposures],
        "candidates": [candidate_to_dict(c) for c in result.candidates],
    }


def format_table(result: SynthesisResult) -> str:
    """A table of the ranked candidates, one line each."""
    lines = [f"{'#':>3} {'faces L,R,T':>12} {'class':16} {'focus':9} {'regions (mm)':>20} {'min':>6} "
             f"{'mu_eff':>6} {'leeway':>7} {'eps':>6}  approach from"]
    for k, c in enumerate(result.candidates):
        sizes = "/".join(f"{s * 1000:.1f}" for s in c.region_sizes)
        a = c.approach_from
        lines.append(f"{k:3d} {','.join(map(str, c.faces)):>12} {c.grasp_class:16} {c.method:9} {sizes:>20} "
                     f"{c.smallest_region * 1000:6.1f} {c.smallest_friction:6.3f} {math.degrees(c.leeway):6.1f}d "
                     f"{c.epsilon:6.3f}  ({a[0]:+.2f}, {a[1]:+.2f}, {a[2]:+.2f})")
    return "\n".join(lines)
