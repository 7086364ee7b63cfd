"""The README's Python example runs as written, and its two commands are the Makefile's."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def test_readme_python_example_runs(tmp_path, monkeypatch, ctx):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    code = code.replace('"assets/', f'"{ROOT}/assets/')
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["img"].shape == (240, 320, 4) and ns["img"].dtype == np.float32
    assert (tmp_path / "sphere.png").stat().st_size > 0
    assert ns["frame"].depth.shape == (240, 320)


def test_readme_commands_match_makefile_and_ci():
    text = (ROOT / "README.md").read_text()
    head = text.split("```sh", 1)[1].split("```", 1)[0]
    assert "make demo" in head and "make test" in head
    mk = (ROOT / "Makefile").read_text()
    assert re.search(r"^demo:", mk, re.M) and re.search(r"^test:", mk, re.M)
    assert "make test" in (ROOT / ".ci" / "run").read_text()
