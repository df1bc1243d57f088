"""Plain-data views of contact candidates for JSON and printing (layer: core)."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from ..types import ContactCandidate
from .synthesizer import FINGER_ORDER, SynthesisConfig, SynthesisResult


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


PATCHES_WORKED_OUT_WHOLE = 500  # up to this many patches every one's reachable part is worked out for a listing


def _every(result: SynthesisResult, every: bool | None) -> bool:
    """Whether a listing works out every patch's reachable part: asked for, or a mesh of at
    most PATCHES_WORKED_OUT_WHOLE patches.  (A scan's tens of thousands take 20 ms each;
    the search works out only those it reaches.)"""
    return len(result.exposures) <= PATCHES_WORKED_OUT_WHOLE if every is None else every


def _exposed_area(e, every: bool) -> float | None:
    """The patch's reachable area, m^2, or None where it was not worked out and need not be."""
    return e.exposed_area if every or e.worked_out else None


def result_to_dict(result: SynthesisResult, scene_name: str, friction: float, fingertip_radius: float,
                   every: bool | None = None) -> dict:
    """The result as plain data; each face's ``exposed_area`` is null where the search did not
    work it out, on a mesh of more than PATCHES_WORKED_OUT_WHOLE patches (``every`` to have
    them all)."""
    every = _every(result, every)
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
                   "exposed_area": None if (a := _exposed_area(e, every)) is None else round(a, 9)}
                  for e in result.exposures],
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


def format_patches(result: SynthesisResult, width: int = 100, every: bool | None = None) -> str:
    """The contact patches of ``result``: a count line (face and rim patches, how many a
    fingertip can reach, how many are sealed off), then every patch as
    ``index:reachable/total cm^2``, its normal spread where it is not planar and ``rim`` or
    ``sealed`` where it is one, wrapped at ``width`` columns (a mesh has hundreds).  On a
    mesh of more than PATCHES_WORKED_OUT_WHOLE patches only those the search worked out show
    their reachable area (``?`` for the rest), unless ``every``."""
    every = _every(result, every)
    sealed = set(result.sealed)
    least = SynthesisConfig().min_reachable_area
    exposures = result.exposures
    areas = [_exposed_area(e, every) for e in exposures]
    known = [a for a in areas if a is not None]
    n_rims = sum(1 for e in exposures if e.rim)
    reachable = sum(1 for e, a in zip(exposures, areas) if a is not None and a >= least and e.index not in sealed)
    cone = f" within {result.patch_cone_deg:g} degrees" if result.patch_cone_deg > 0 else ""
    head = f"contact patches{cone}: {len(exposures)} ({len(exposures) - n_rims} on faces, {n_rims} on rims; "
    if len(known) < len(exposures):
        head += (f"reachable parts worked out for the {len(known)} the search reached, {reachable} of them reachable "
                 f"by a fingertip; {len(sealed)} sealed off; --all-patches works out every one, slow on a dense mesh)")
    else:
        head += f"{reachable} reachable by a fingertip, {len(sealed)} sealed off)"
    entries = [f"{e.index}:" + ("?" if a is None else f"{a * 1e4:.1f}") + f"/{e.area * 1e4:.1f}"
               + (f"/{math.degrees(e.spread):.1f}d" if e.spread > 0 else "") + ("/rim" if e.rim else "")
               + ("/sealed" if e.index in sealed else "") for e, a in zip(exposures, areas)]
    body = textwrap.fill("  ".join(entries), width=width, initial_indent="  ", subsequent_indent="  ",
                         break_on_hyphens=False, break_long_words=False)
    legend = "  (index:reachable/total cm^2, then the normal spread where not planar, rim, sealed)"
    return "\n".join([head, legend, body]) if entries else head
