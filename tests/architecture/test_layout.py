"""The README's Layout section lists every module and shader file, and nothing that is not there."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def documented() -> set[str]:
    """Paths named in the Layout block: one entry per line, nesting by two-space indentation."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Layout\n", 1)[1]
    block = re.search(r"```\n(.*?)```", section, re.S).group(1)
    stack: list[tuple[int, str]] = []
    out = set()
    for line in block.splitlines():
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        entry = line.split()[0]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path = "".join(p for _, p in stack) + entry
        if entry.endswith("/"):
            stack.append((indent, entry))
        out.add(path)
    return out


def actual() -> set[str]:
    files = {p.relative_to(ROOT).as_posix() for p in (ROOT / "wgpu_illum").rglob("*.py")
             if p.name != "__init__.py" or p.parent == ROOT / "wgpu_illum"}
    files |= {p.relative_to(ROOT).as_posix() for p in (ROOT / "wgsl").glob("*.wgsl")}
    return files


def test_layout_lists_every_module_and_shader():
    doc = {d for d in documented() if d.endswith((".py", ".wgsl"))}
    missing = sorted(actual() - doc)
    stale = sorted(doc - actual())
    assert not missing, f"not in README's Layout: {missing}"
    assert not stale, f"in README's Layout but not in the tree: {stale}"


def test_layout_folders_exist():
    for d in documented():
        if d.endswith("/"):
            assert (ROOT / d).is_dir(), d
