"""Approach figures (issue 5): the direction search at 5 degrees, the approach construction on
the default scene, and how often the report's grown objects refuse directions that are clear."""

from __future__ import annotations

from pathlib import Path

from bench.common import Row, median_time

ROOT = Path(__file__).resolve().parents[1]


def run() -> list[Row]:
    from grasp_nodes.core.approach import plan_approach
    from grasp_nodes.core.approach.direction import DirectionSearch, wrist_frame
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.feasibility import wrist_stage
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    rows = []
    for name, target in (("config/scenes/default.yaml", "block_a"), ("tests/scenes/obstacle_above.yaml", "target"),
                         ("tests/scenes/fig_4_4.yaml", "target")):
        scene = load_scene(ROOT / name, robot.lower, robot.upper)
        checker = CollisionChecker(robot, scene)
        w = wrist_stage(robot, scene, target, synthesize(scene, target, robot.fingertip_radius).candidates[:12],
                        checker=checker)
        if w.grasp is None:
            continue
        frame = wrist_frame(robot, scene.T_world_base, w.grasp.q)
        t_search = median_time(lambda sc=scene, fr=frame: DirectionSearch(sc, fr).search(5.0), repeat=5)
        search = DirectionSearch(scene, frame)
        _, _, grown, exact = search.clear_map(5.0)
        refused = grown < search.length
        wrongly = refused & (exact >= search.length)
        excess = (exact - grown)[wrongly]
        stem = Path(name).stem
        rows.append(Row("5", f"{stem}: direction search at 5 deg", t_search * 1e3, "ms", "target", 50.0, "< 50 ms"))
        if name.endswith("default.yaml"):
            t_build = median_time(lambda sc=scene, ch=checker, tg=target, g=w.grasp: plan_approach(robot, sc, ch, tg, g.q, g.candidate),
                                  repeat=3)
            rows.append(Row("5", f"{stem}: approach construction (direction + path, checked at 5 mm)", t_build * 1e3, "ms",
                            "target", 200.0, "< 200 ms"))
        rows.append(Row("5", f"{stem}: directions the grown objects refuse though clear ({int(wrongly.sum())} of "
                        f"{int(refused.sum())} refused, {refused.size} in all)",
                        float(wrongly.sum() / max(1, refused.sum())) * 100, "%", "exact cylinder (FCL)", None,
                        "report 4.1.2 item 2"))
        if len(excess):
            rows.append(Row("5", f"{stem}: clear distance those directions lose (exact minus grown, exact capped at 1 m)",
                            float(excess.mean() * 1000), "mm", "exact cylinder (FCL)", None, ""))
    return rows
