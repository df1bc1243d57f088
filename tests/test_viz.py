"""The pictures: the close-up camera of `grasp plan --png` and the patch colours of
`grasp contacts --png`, by hand computations; a mesh's contacts picture is written."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from grasp_nodes.core.mesh_import import solid_from_mesh
from grasp_nodes.core.stability.exposure import group_patches, patch_exposures
from grasp_nodes.viz.contacts_plot import _patch_colours
from grasp_nodes.viz.plan_plot import closeup_view


def test_closeup_looks_across_thumb_and_fingers_raised_towards_the_palm():
    # palm above (+z), fingers at x = -0.02, thumb at x = +0.02: the thumb-to-fingers line is
    # x, so the camera looks along y (the side with +x+y first when level), raised 30 deg
    P = np.array([[-0.02, -0.01, 0.4], [-0.02, 0.01, 0.4], [0.02, 0.0, 0.4]])
    elev, azim = closeup_view(P, np.array([0.0, 0.0, 1.0]))
    assert math.isclose(elev, 30.0, abs_tol=1e-9) and math.isclose(azim, 90.0, abs_tol=1e-9)
    # palm along +x, thumb above the fingers: level, between y and the palm, 60 deg round from x
    Q = np.array([[0.5, -0.01, 0.40], [0.5, 0.01, 0.40], [0.5, 0.0, 0.44]])
    elev, azim = closeup_view(Q, np.array([1.0, 0.0, 0.0]))
    assert math.isclose(elev, 0.0, abs_tol=1e-9) and math.isclose(azim, 60.0, abs_tol=1e-9)
    # a side with a rising component is taken from above
    elev, _ = closeup_view(P, np.array([0.0, -1.0, 1.0]) / math.sqrt(2))
    assert elev > 0


def test_faces_of_one_patch_share_a_colour():
    cyl = trimesh.creation.cylinder(radius=0.02, height=0.06, sections=24)
    poly, _ = solid_from_mesh(cyl.vertices, cyl.faces)
    grouping = group_patches(poly, math.radians(10))
    exposures = patch_exposures(poly, [], 0.01, grouping)
    used = {0}
    colours = _patch_colours(poly, exposures, used)
    assert len(colours) == len(poly.faces)
    for e in exposures:
        assert len({colours[int(f)] for f in e.faces}) == 1
    per_patch = [colours[int(e.faces[0])] for e in exposures]
    assert len(set(per_patch[:20])) == min(20, len(exposures))  # patches 0-19 each their own colour
    # the candidate's patch in full colour; unused, the same patch is muted
    muted = _patch_colours(poly, exposures, set())
    first = int(exposures[0].faces[0])
    assert colours[first] != muted[first] and colours[int(exposures[1].faces[0])] == muted[int(exposures[1].faces[0])]


def test_contacts_picture_of_a_mesh_is_written(tmp_path, robot):
    from test_meshes import _mesh_scene

    from grasp_nodes.cli import main

    mesh = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=48)
    path = _mesh_scene(tmp_path, mesh, 0.4 + 0.035, name="cyl.stl")
    png = tmp_path / "contacts.png"
    assert main(["contacts", "--scene", str(path), "--object", "m", "--png", str(png)]) == 0
    import matplotlib.image

    img = matplotlib.image.imread(str(png))
    assert img.shape[0] > 300 and img.shape[1] > 1000


def test_a_no_plan_picture_gives_its_reason_in_whole_words(robot, default_scene, tmp_path, monkeypatch):
    """The title of a `grasp plan --png` without a plan names the stage and the reason, cut
    at a word with " ..." when it is long (it was cut at 60 characters: "(12 reached the )"),
    and the picture is drawn without a legend of nothing (matplotlib warned of it)."""
    import warnings

    import grasp_nodes.viz.plan_plot as plan_plot
    from grasp_nodes.core.errors import ResultCode
    from grasp_nodes.core.types import PlanResult

    message = ("no way to hold any of 2 candidates survived (12 reached the wrist stage); last: still colliding "
               "after 50 iterations, 15.3 mm deep and no longer falling (0 arm and 1 finger contacts on 'box')")
    result = PlanResult(default_scene.name, "block_a", ResultCode.PLANNING_FAILED, message, stage="wrist")
    titles = []

    def keep(fig, png, dpi):
        titles.append(fig._suptitle.get_text())
        return png

    monkeypatch.setattr(plan_plot, "save_figure", keep)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        plan_plot.draw_plan(robot, default_scene, result, tmp_path / "p.png")
    (title,) = titles
    said = title.split("no plan (wrist: ", 1)[1].rsplit(")", 1)[0]
    assert said.endswith(" ...") and message.startswith(said[:-4]) and message[len(said) - 4] == " "
    assert len(said) <= 90
