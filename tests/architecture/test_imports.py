"""The house's rules: layers import one way, no cycles, the runtime never needs a test-only package."""

from wgpu_illum.testing import imports as I


def test_the_package_keeps_its_layers():
    bad = I.check()
    assert bad == [], "\n".join(bad)


def test_every_module_is_in_a_layer_folder_or_the_app():
    g = I.graph()
    assert len(g) > 40
    app = sorted(m for m in g if I.layer_of(m) == "app")
    assert app == ["wgpu_illum", "wgpu_illum.__main__", "wgpu_illum.cli"], app
    for layer in I.LAYERS:
        if layer != "app":
            assert any(I.layer_of(m) == layer for m in g), f"no module in {layer}/"


def test_the_twin_imports_only_the_core():
    g = I.graph()
    twin = {m: d for m, d in g.items() if I.layer_of(m) == "reference"}
    assert twin
    for mod, deps in twin.items():
        for dep in deps:
            if dep.startswith("wgpu_illum."):
                assert I.layer_of(dep) in ("core", "reference"), (mod, dep)


def test_the_checker_sees_each_kind_of_violation():
    """The rules fire on a graph that breaks them (so the first test can fail)."""
    g = I.graph()
    g["wgpu_illum.reference.lighting"]["wgpu_illum.gpu.renderer"] = 1          # twin -> GPU side
    g["wgpu_illum.core.layout"]["wgpu_illum.scene.model"] = 2                  # core -> above it
    g["wgpu_illum.plan.auto"]["wgpu_illum.plan.frame"] = 3                     # with frame -> auto: a cycle
    g["wgpu_illum.plan.frame"]["wgpu_illum.plan.auto"] = 4
    g["wgpu_illum.gpu.renderer"]["hypothesis"] = 5                             # runtime -> test-only
    bad = "\n".join(I.check(g))
    assert "reference imports wgpu_illum.gpu.renderer (gpu)" in bad
    assert "core imports wgpu_illum.scene.model (scene)" in bad
    assert "import cycle: wgpu_illum.plan.auto -> wgpu_illum.plan.frame -> wgpu_illum.plan.auto" in bad
    assert "the runtime imports hypothesis, a test-only dependency" in bad


def test_test_only_dependencies_come_from_pyproject():
    only = I.test_only_dependencies()
    assert {"hypothesis", "pytest"} <= only
    assert "numpy" not in only and "matplotlib" not in only
