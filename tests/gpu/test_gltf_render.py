"""glTF scenes on the GPU (issue 16): the issue's file (a blue sphere, a floor, a point light, a
spotlight, a camera) renders lit, within the float64 twin's bound, the same from .glb and from
.gltf + .bin; a texture with its sampler lands the right way up."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.scene.files import load_scene
from wgpu_illum.testing.gltf_files import lit_scene

pytestmark = pytest.mark.gpu


def test_issue_file_renders_lit_and_within_the_twin(renderer, tmp_path, within_reference):
    scene = load_scene(lit_scene().write(tmp_path / "lit.glb"))
    res = renderer.render_frame(scene, size=(160, 120), visibility=True)
    within_reference(res)
    c = res.color[..., :3]
    # the sphere (centre near row 70, column 80): blue, brighter towards the point light (+x, +y) than below
    top, bottom = c[58, 88], c[80, 80]
    assert top[2] > top[0] and top[2] > 0.2 and top.sum() > 2 * bottom.sum()
    other = load_scene(lit_scene().write(tmp_path / "lit.gltf"))
    assert np.array_equal(renderer.render(other, size=(160, 120)), res.color)


def _interior(vis_a, vis_b):
    """Pixels covered by the same object in both visibility buffers, with their 8 neighbours too."""
    obj_a, obj_b = vis_a[..., 0], vis_b[..., 0]
    same = (obj_a == obj_b) & (obj_a > 0)
    inner = same.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(same, dy, 0), dx, 1) & (np.roll(np.roll(obj_a, dy, 0), dx, 1) == obj_a)
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    return inner


def test_export_then_import_gives_the_same_image(renderer, tmp_path):
    """Round trip: the default scene (three shading modes, point + spot + directional lights with
    attenuation, a box, a torus, a squashed sphere) written as GLB and read back.  On pixels fully
    covered by the same object in both images the difference is within the sum of the two images'
    own bounds against the float64 twin (each is within its bound of the exact value)."""
    from wgpu_illum.plan.gltf_export import export_gltf
    from wgpu_illum.reference.image import reshade

    root = Path(__file__).resolve().parents[2]
    scene = load_scene(root / "assets" / "scenes" / "default.toml")
    notes = export_gltf(scene, tmp_path / "out.glb")
    assert any("attenuation" in n for n in notes)
    back = load_scene(tmp_path / "out.glb")
    assert back.output == scene.output and back.ambient == scene.ambient
    assert [o.shading for o in back.objects] == [o.shading for o in scene.objects]
    a = renderer.render_frame(scene, size=(192, 108), visibility=True)
    b = renderer.render_frame(back, size=(192, 108), visibility=True)
    _, bound_a, _ = reshade(a.plan, a.visibility)
    _, bound_b, _ = reshade(b.plan, b.visibility)
    inner = _interior(a.visibility, b.visibility)
    assert inner.sum() > 0.3 * inner.size
    diff = np.abs(a.color[..., :3] - b.color[..., :3])
    assert (diff <= bound_a + bound_b)[inner].all()


def _picture_quad(tmp_path, how: str, primitives: int = 1, emissive: bool = False):
    """A quad facing +z under a directional light along -z, textured with an embedded PNG whose
    top half is red and bottom half blue (``how``: "view" - a GLB bufferView - or "data" - a
    data: URI), with glTF's uvs (v down: v = 0 is the image's top row).  ``primitives`` 2 adds a
    second, hidden copy behind it (z = -0.5) in the same mesh; ``emissive``: the picture is the
    emissiveTexture (emissiveFactor 1) of a black material instead of its base colour."""
    import base64

    from wgpu_illum.images.write import png_bytes
    from wgpu_illum.testing.gltf_files import GltfBuilder
    img = np.zeros((8, 8, 4), np.float32)
    img[:4] = (1, 0, 0, 1)
    img[4:] = (0, 0, 1, 1)
    png = png_bytes(img)
    b = GltfBuilder()
    if how == "view":
        b.blob += b"\0" * (-len(b.blob) % 4)
        view = b._add("bufferViews", {"buffer": 0, "byteOffset": len(b.blob), "byteLength": len(png)})
        b.blob += png
        b.js["buffers"][0]["byteLength"] = len(b.blob)
        b.js["images"] = [{"bufferView": view, "mimeType": "image/png"}]
    else:
        b.js["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}]
    b.js["textures"] = [{"source": 0, "sampler": 0}]
    b.js["samplers"] = [{"magFilter": 9728, "minFilter": 9728}]
    if emissive:
        mat = b.material(pbrMetallicRoughness={"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0.0},
                         emissiveTexture={"index": 0}, emissiveFactor=[1.0, 1.0, 1.0])
    else:
        mat = b.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}, "metallicFactor": 0.0})
    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float)
    prims = [b.primitive(p + [0, 0, -0.5 * k], np.tile([0.0, 0, 1], (4, 1)), uv, faces=[[0, 1, 2], [0, 2, 3]],
                         material=mat) for k in range(primitives)]
    b.node(mesh=b.mesh(*prims))
    b.node(extensions={"KHR_lights_punctual": {"light": b.light(type="directional", intensity=float(np.pi))}})
    return b.write(tmp_path / f"pic_{how}.glb")


@pytest.mark.parametrize("how", ["view", "data"])
def test_embedded_images_are_textures_the_right_way_up(renderer, tmp_path, how, within_reference):
    scene = load_scene(_picture_quad(tmp_path, how))
    assert scene.materials[next(k for k in scene.materials if k != "default")].texture.path == f"pic_{how}.glb#images/0"
    res = renderer.render_frame(scene, size=(64, 64), visibility=True)
    within_reference(res)
    top, bottom = res.color[24, 32, :3], res.color[40, 32, :3]
    assert top[0] > 0.9 and top[2] < 0.05 and bottom[2] > 0.9 and bottom[0] < 0.05


@pytest.mark.parametrize("primitives", [1, 2])
def test_whole_file_gltf_mesh_is_textured_as_its_parts(renderer, tmp_path, primitives):
    """``mesh = "x.glb"`` without ``part`` (trimesh's loader, which turns v up) and ``part = [0, 0]``
    (our accessors) give the same uvs, glTF's: the red top half of the picture at the top."""
    import dataclasses
    scene = load_scene(_picture_quad(tmp_path, "view", primitives))
    assert scene.objects[0].part == (0, 0)
    whole = dataclasses.replace(scene, objects=[dataclasses.replace(scene.objects[0], part=None)])
    a = renderer.render_frame(scene, size=(64, 64), visibility=True)
    b = renderer.render_frame(whole, size=(64, 64), visibility=True)
    for res in (a, b):
        top, bottom = res.color[24, 32, :3], res.color[40, 32, :3]
        assert top[0] > 0.9 and top[2] < 0.05 and bottom[2] > 0.9 and bottom[0] < 0.05
    covered = (a.visibility[..., 0] > 0) & (b.visibility[..., 0] > 0)
    assert covered.sum() > 1000
    assert np.abs(a.color[..., :3] - b.color[..., :3])[covered].max() <= 1 / 255


@pytest.mark.parametrize("shading", ["phong", "gouraud"])
def test_light_range_window_renders_within_the_twin(renderer, tmp_path, within_reference, shading):
    """A point light with range 3 one unit above a floor: lit inside d < 3 (r < 2.83 on the floor),
    black beyond, darker than without the range near the edge; within the twin's bound (the Phong
    pass without flat varyings: the five flat vec4 of a light have no room for its range)."""
    text = ('[camera]\neye = [0, 9, 0.01]\ntarget = [0, 0, 0]\nfov_y = 60\n'
            '[[lights]]\ntype = "point"\nposition = [0, 1, 0]\nattenuation = [0, 0, 1]\nintensity = 2\nRANGE\n'
            f'[[objects]]\nprimitive = {{kind = "plane", size = [10, 10], divisions = [DIV, DIV]}}\nshading = "{shading}"\n')
    text = text.replace("DIV", "64" if shading == "gouraud" else "2")     # Phong: large triangles
    (tmp_path / "r.toml").write_text(text.replace("RANGE", "range = 3"))
    (tmp_path / "n.toml").write_text(text.replace("RANGE", ""))
    a = renderer.render_frame(load_scene(tmp_path / "r.toml"), size=(96, 96), visibility=True)
    b = renderer.render_frame(load_scene(tmp_path / "n.toml"), size=(96, 96), visibility=True)
    within_reference(a)
    within_reference(b)
    lum = a.color[..., :3].mean(-1)
    lum_b = b.color[..., :3].mean(-1)
    # pixel (row, col) -> floor radius: the image spans 2 * 9 tan(30 deg) = 10.39 units
    yy, xx = np.mgrid[0:96, 0:96]
    r = np.hypot(xx + 0.5 - 48, yy + 0.5 - 48) * (2 * 9 * np.tan(np.radians(30)) / 96)
    inside, beyond, edge = r < 1.0, (r > 3.2) & (r < 4.5), (r > 2.0) & (r < 2.6)
    assert (lum[inside] > 0.5).all() and (lum[beyond] == 0).all() and (lum_b[beyond] > 0).all()
    assert (lum[edge] < 0.6 * lum_b[edge]).all()


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_emissive_texture_is_the_emission_the_right_way_up(renderer, tmp_path, within_reference, shading):
    """glTF's emissiveTexture (x emissiveFactor) as the material's emission map: a black quad
    emitting the picture (red top, blue bottom) in every shading mode, within the twin's bound."""
    import dataclasses
    scene = load_scene(_picture_quad(tmp_path, "view", emissive=True))
    assert not [w for w in scene.warnings if "emissiveTexture" in w]
    mat = scene.materials[scene.objects[0].material]
    assert mat.emission == (1.0, 1.0, 1.0) and mat.emission_map.path == "pic_view.glb#images/0"
    scene = dataclasses.replace(scene, objects=[dataclasses.replace(scene.objects[0], shading=shading)])
    res = renderer.render_frame(scene, size=(64, 64), visibility=True)
    within_reference(res)
    top, bottom = res.color[24, 32, :3], res.color[40, 32, :3]
    assert top[0] > 0.99 and top[1:].max() < 0.01 and bottom[2] > 0.99 and bottom[:2].max() < 0.01


def test_emission_map_with_the_other_maps_within_the_twin(renderer, tmp_path, within_reference):
    """An emission map beside a base texture on a Gouraud sphere (the split terms), beside a bump
    map on a Phong sphere (one mesh-uv varying for both) and alone on a flat one: within the
    twin's bound, and the map's green top rows emitted at each sphere's pole (v = 0)."""
    from wgpu_illum.images.write import write_image
    img = np.full((16, 32, 3), 0.25, np.float32)
    img[:4] = (0, 1, 0)
    write_image(tmp_path / "em.png", img)
    chk = np.indices((8, 8)).sum(0) % 2
    write_image(tmp_path / "base.png", np.repeat(chk[..., None], 3, -1).astype(np.float32) * 0.7 + 0.3)
    (tmp_path / "s.toml").write_text(
        'ambient = 0.05\n[camera]\neye = [0, 0, 6]\nfov_y = 50\n[[lights]]\ntype = "point"\nposition = [3, 3, 3]\n'
        '[materials.t]\nk_d = 0.6\nemission = [0.8, 0.8, 0.8]\ntexture = {path = "base.png"}\n'
        'emission_map = {path = "em.png", wrap = ["repeat", "clamp"]}\n'
        '[materials.b]\nk_d = 0.6\nk_s = 0.3\nemission = 0.5\nemission_map = {path = "em.png"}\n'
        'bump = {path = "base.png", scale = 0.05}\n'
        '[materials.f]\nemission = [2, 1, 1]\nemission_map = {path = "em.png"}\n'
        '[[objects]]\nprimitive = "sphere"\nmaterial = "t"\nshading = "gouraud"\ntransform = {translate = [-1.6, 0, 0]}\n'
        '[[objects]]\nprimitive = "sphere"\nmaterial = "b"\ntransform = {translate = [0.0, 0, 0]}\n'
        '[[objects]]\nprimitive = "sphere"\nmaterial = "f"\nshading = "flat"\ntransform = {translate = [1.6, 0, 0]}\n')
    res = renderer.render_frame(load_scene(tmp_path / "s.toml"), size=(160, 80), visibility=True)
    _, _, covered = within_reference(res)
    assert covered.sum() > 0.1 * covered.size
    top_rows = []
    for k in range(3):                                      # just below each sphere's top pixel
        rows, cols = np.nonzero(res.visibility[..., 0] == k + 1)
        c = int(np.median(cols))
        top_rows.append(res.color[rows[cols == c].min() + 1, c, :3])
    for rgb in top_rows:
        assert rgb[1] > rgb[0] + 0.2 and rgb[1] > rgb[2] + 0.2, rgb


@pytest.mark.gpu
def test_a_grey_emission_map_emits_grey(renderer, tmp_path, within_reference):
    """A 1-channel emission map is stored with its one channel on the GPU (issue 13's stored
    textures): read through its texel format word it is grey, E = (g, g, g), within the twin
    (without the format word the GPU read (g, 0, 0): a red emission)."""
    from wgpu_illum.images.write import write_image
    write_image(tmp_path / "em.png", np.full((8, 8, 1), 0.5, np.float32))
    (tmp_path / "s.toml").write_text(
        'ambient = 0\n[camera]\neye = [0, 0, 3]\nfov_y = 40\n[materials.m]\nk_d = 0\nk_a = 0\n'
        'emission = [1, 1, 1]\nemission_map = {path = "em.png"}\n'
        '[[objects]]\nprimitive = "plane"\nmaterial = "m"\ntransform = {rotate = [90, 0, 0]}\n')
    res = renderer.render_frame(load_scene(tmp_path / "s.toml"), size=(32, 32), visibility=True)
    _, _, covered = within_reference(res)
    c = res.color[16, 16, :3]
    assert covered[16, 16] and abs(c[0] - c[1]) < 2e-3 and abs(c[0] - c[2]) < 2e-3 and c[1] > 0.3, c
