"""The README's layout section against the tree: everything it lists exists, and every
module of the package and every folder of the repository is listed."""

from __future__ import annotations

import re
import subprocess

from conftest import REPO


def _layout_entries() -> dict[str, str]:
    text = (REPO / "README.md").read_text()
    block = re.search(r"## Layout\n.*?```\n(.*?)```", text, re.S).group(1)
    entries = {}
    for line in block.splitlines():
        if line.strip():
            path, _, what = line.partition(" ")
            entries[path] = what.strip()
    return entries


def test_layout_section_matches_the_tree():
    entries = _layout_entries()
    assert all(what for what in entries.values()), "every entry says what it is"
    missing = [p for p in entries if not (REPO / p).exists()]
    assert not missing, f"listed but not in the tree: {missing}"
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    modules = [f for f in tracked if f.startswith("grasp_nodes/") and f.endswith(".py") and not f.endswith("__init__.py")]
    unlisted = []
    for m in modules:
        folder = m.rsplit("/", 1)[0] + "/"
        stem = m.rsplit("/", 1)[1][:-3]
        # a module is listed by its path, or by name on its folder's line (the pictures)
        if m not in entries and not re.search(rf"\b{stem}\b", entries.get(folder, "")):
            unlisted.append(m)
    assert not unlisted, f"modules the layout leaves out: {unlisted}"
    folders = {f.split("/", 1)[0] + "/" for f in tracked if "/" in f} - {"grasp_nodes/"}
    assert folders <= set(entries), f"folders the layout leaves out: {sorted(folders - set(entries))}"
