"""wgpu-illum bake / wi.bake (radiosity/run.py): the maps and DIR/baked.toml it writes, the [bake]
table and per-object `bake`, the time limit, and the one-line errors before any GPU work."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum import cli
from wgpu_illum.radiosity.run import bake_settings, toml_text
from wgpu_illum.images.write import read_image

ROOT = Path(__file__).resolve().parents[2]

SCENE = """
ambient = [0.0, 0.0, 0.0]
output = {width = 48, height = 32}
camera = {eye = [0.0, 2.0, 4.0], target = [0.0, 0.0, 0.0]}
[[lights]]
type = "point"
position = [0.5, 2.0, 0.5]
intensity = 2.0
attenuation = [0.0, 0.0, 1.0]
[bake]
bounces = 2
resolution = 3.0
rays = 16
mode = "all"
[materials.floor]
k_a = [0.0, 0.0, 0.0]
k_d = [0.8, 0.8, 0.8]
k_s = [0.0, 0.0, 0.0]
[materials.floor.texture]
path = "TEXTURE"
[materials.ball]
k_a = [0.0, 0.0, 0.0]
k_d = [0.8, 0.2, 0.2]
k_s = [0.5, 0.5, 0.5]
[[objects]]
material = "floor"
primitive = {kind = "plane", size = [3.0, 3.0]}
[[objects]]
material = "ball"
bake = false
primitive = {kind = "box", size = [0.8, 0.8, 0.8]}
transform = {translate = [0.0, 0.4, 0.0]}
"""


def write_scene(folder: Path, text: str = SCENE) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "scene.toml"
    p.write_text(text.replace("TEXTURE", str(Path("..") / "tex" / "checker.png")))
    (folder.parent / "tex").mkdir(exist_ok=True)
    (folder.parent / "tex" / "checker.png").write_bytes((ROOT / "assets/textures/checker.png").read_bytes())
    return p


@pytest.mark.gpu
@pytest.mark.slow
def test_bake_writes_maps_and_a_scene_that_renders_them(tmp_path):
    scene = wi.load_scene(write_scene(tmp_path / "src"))
    out = tmp_path / "out"
    report = wi.bake(scene, out)
    assert set(report.maps) == {0}                                  # the box has bake = false
    assert not (out / "lightmap_001.exr").exists()
    lm = read_image(report.maps[0])
    assert lm.shape[2] >= 3 and lm[..., :3].max() > 0.05             # lit by the point light
    assert report.result.bounces == 2 and report.result.rays == 16
    data = tomllib.loads((out / "baked.toml").read_text())
    floor = data["materials"][data["objects"][0]["material"]]
    assert floor["lightmap"] == {"path": "lightmap_000.exr", "mode": "add", "intensity": 1.0,
                                 "colorspace": "linear", "margin": 0, "lights_diffuse": False}
    assert data["objects"][0]["mesh"] == "mesh_000.glb" and "primitive" not in data["objects"][0]
    assert data["objects"][1]["material"] == "ball"                  # not baked: unchanged
    assert "diffuse" not in data["lights"][0] and "specular" not in data["lights"][0]   # the lights unchanged
    assert "bake" not in data
    # the texture's path, relative to the source scene, now resolves from DIR
    baked = wi.load_scene(out / "baked.toml")
    tex = baked.resolve_path(baked.materials[data["objects"][0]["material"]].texture.path)
    assert tex.resolve() == (tmp_path / "tex" / "checker.png").resolve()
    img = wi.render(baked)
    assert img.shape == (32, 48, 4) and np.isfinite(img).all()


@pytest.mark.gpu
def test_mode_all_leaves_the_objects_not_baked_their_diffuse_light(tmp_path):
    """Mode "all": only the baked floor takes its lights' diffuse light from its map; the box
    (bake = false) is shaded live as in the source scene, so its pixels in the baked scene's
    render are the source render's to the bit (before: the baked scene's lights had diffuse 0
    for every object, and the box kept only its highlight)."""
    import dataclasses
    scene = wi.load_scene(write_scene(tmp_path / "src"))
    wi.bake(scene, tmp_path / "out", bounces=0)
    baked = wi.load_scene(tmp_path / "out" / "baked.toml")
    r = wi.Renderer()
    src, out = r.render(scene)[..., :3], r.render(baked)[..., :3]
    alone = r.render(dataclasses.replace(scene, objects=[scene.objects[1]]))[..., :3]
    box = alone.max(-1) > 0.05                                        # the box's lit pixels
    assert box.sum() > 20
    np.testing.assert_array_equal(out[box], src[box])
    assert (out[~box].max(-1) > 0.05).sum() > 100                     # the floor is lit, by its map


@pytest.mark.gpu
def test_mode_indirect_keeps_the_lights_and_bakes_less(tmp_path):
    text = SCENE.replace('mode = "all"', 'mode = "indirect"')
    scene = wi.load_scene(write_scene(tmp_path / "src", text))
    r_ind = wi.bake(scene, tmp_path / "ind")
    data = tomllib.loads((tmp_path / "ind" / "baked.toml").read_text())
    assert "diffuse" not in data["lights"][0]
    ind = read_image(r_ind.maps[0])[..., :3]
    res = r_ind.result
    np.testing.assert_allclose(res.light - res.direct, res.indirect())
    assert ind.max() < (res.per_object(res.light)[0]).max()          # the direct part is not in it


@pytest.mark.gpu
def test_time_limit_ends_with_the_maps_so_far(tmp_path):
    scene = wi.load_scene(write_scene(tmp_path / "src"))
    report = wi.bake(scene, tmp_path / "out", rays=64, time_limit=1e-6)
    assert report.result.stopped == "time limit"
    assert report.result.rays == 16                                  # one pass of the four asked for
    assert "stopped at the time limit" in report.summary()
    assert (tmp_path / "out" / "lightmap_000.exr").exists()


def test_settings_from_the_bake_table_and_overrides(tmp_path):
    scene = wi.load_scene(write_scene(tmp_path / "src"))
    assert bake_settings(scene) == (2, 0.0, 3.0, "all", 16)
    scene.bake.bounces = "converge"
    assert bake_settings(scene, resolution=5)[:3] == (64, 1e-3, 5.0)
    assert bake_settings(scene, bounces=0)[0] == 0


@pytest.mark.parametrize("args,message", [
    (["--bounces", "65"], "--bounces: must be an integer in [0, 64] or 'converge' (got 65)"),
    (["--bounces", "lots"], "argument --bounces: must be an integer in [0, 64] or 'converge' (got 'lots')"),
    (["--resolution", "0"], "--resolution: must be in (0, 1024] texels per unit (got 0)"),
    (["--rays", "8"], "--rays: must be an integer in [16, 4096] (got 8)"),
    (["--time-limit", "0"], "--time-limit: must be > 0 seconds (got 0)"),
])
def test_bad_arguments_are_one_line_before_any_gpu_work(tmp_path, capsys, args, message):
    scene = write_scene(tmp_path / "src")
    try:
        rc = cli.main(["bake", str(scene), "-o", str(tmp_path / "out"), *args])
    except SystemExit as e:                  # argparse's own check of the value's form
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_a_scene_with_nothing_to_bake_is_refused(tmp_path):
    scene = wi.load_scene(write_scene(tmp_path / "src", SCENE.replace('material = "floor"\n', 'material = "floor"\nbake = false\n')))
    with pytest.raises(wi.InputError, match="no object to bake"):
        wi.bake(scene, tmp_path / "out")


@pytest.mark.parametrize("line,message", [
    ("bounces = 65", "bake.bounces: must be an integer in [0, 64] or 'converge' (got 65)"),
    ('bounces = "forever"', "bake.bounces: must be an integer in [0, 64] or 'converge' (got 'forever')"),
    ('mode = "some"', "bake.mode: must be one of 'indirect', 'all' (got 'some')"),
    ("rays = 5000", "bake.rays: must be an integer in [16, 4096] (got 5000)"),
    ("resolution = 0", "bake.resolution: must be > 0 (got 0)"),
    ("residual = 2", "bake.residual: must be in [0, 1] (got 2)"),
])
def test_bake_table_ranges(tmp_path, line, message):
    key = line.split(" ")[0]
    text = "\n".join(ln for ln in SCENE.splitlines() if not ln.startswith(key + " ") or "[" in ln)
    text = text.replace("[bake]\n", f"[bake]\n{line}\n")
    with pytest.raises(wi.InputError, match=None) as e:
        wi.load_scene(write_scene(tmp_path / "src", text))
    assert message in str(e.value)


def test_toml_text_reads_back():
    data = {"a": 1, "b": [1.5, 2.0], "c": {"x y": "q\"uote", "t": True}, "objects": [{"k": 1}, {"k": 2}]}
    assert tomllib.loads(toml_text(data)) == data


@pytest.mark.gpu
@pytest.mark.slow
def test_conform_suite_radiosity_writes_its_report(tmp_path, capsys):
    assert cli.main(["conform", "--suite", "radiosity", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Howell C-11" in out and "GPU against the twin" in out and "result: conforms" in out
    cases = __import__("json").loads((tmp_path / "radiosity.json").read_text())
    assert len(cases) == 5 and all(c["ok"] and c["error"] <= c["bound"] for c in cases)
