"""Fuzzing scene files: every mutated scene loads or fails with our own error, never a trace."""

from __future__ import annotations

import copy
import math

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grasp_nodes.core.errors import SceneError
from grasp_nodes.core.files import DEFAULT_SCENE
from grasp_nodes.core.world import load_scene

BASE = yaml.safe_load(DEFAULT_SCENE.read_text())


def _paths(doc, prefix=()):
    """Every (path, value) in a nested dict/list document."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


PATHS = [p for p, _ in _paths(BASE) if p]
REPLACEMENTS = st.sampled_from([None, "text", -1, 0, 1e300, -1e300, math.nan, math.inf, [], {}, [1, 2], True,
                                [[0, 1, 2]], "../../etc/passwd", 3.5])


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PATHS), st.sampled_from(["remove", "replace", "truncate"]), REPLACEMENTS),
                min_size=1, max_size=3))
def test_mutated_scenes_load_or_fail_cleanly(tmp_path_factory, robot, mutations):
    doc = copy.deepcopy(BASE)
    for path, action, value in mutations:
        parent = doc
        try:
            for key in path[:-1]:
                parent = parent[key]
            last = path[-1]
            if action == "remove":
                del parent[last]
            elif action == "truncate" and isinstance(parent[last], list) and parent[last]:
                parent[last] = parent[last][:-1]
            else:
                parent[last] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed this path
    path = tmp_path_factory.mktemp("fuzz") / "scene.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        load_scene(path, robot.lower, robot.upper)
    except SceneError as exc:
        assert str(path) in str(exc)  # one message naming the file
