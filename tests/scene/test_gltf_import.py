"""glTF scenes in (issue 16): a .glb / .gltf as a whole scene, [[gltf]] imports in TOML, the node
hierarchy, cameras, KHR_lights_punctual, the material conversion, the not-used warnings and the
path rules.  CPU only: the files are built in code (wgpu_illum.testing.gltf_files)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.mesh.loaders import load_mesh
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.scene.files import load_scene
from wgpu_illum.scene.gltf_convert import fit_spot_exponent, pbr_to_phong, spot_falloff
from wgpu_illum.testing.gltf_files import GltfBuilder, lit_scene, quad, uv_sphere


@pytest.fixture
def lit(tmp_path):
    return lit_scene().write(tmp_path / "lit.glb")


def test_whole_glb_scene_objects_materials_lights_camera(lit):
    s = load_scene(lit)
    assert [(o.mesh, o.part, o.material) for o in s.objects] == [
        ("lit.glb", (0.0, 0.0), "lit/blue"), ("lit.glb", (0.0, 1.0), "lit/floor")]
    blue = s.materials["lit/blue"]
    assert blue.k_d == pytest.approx((0.1, 0.3, 0.9)) and blue.n_s == pytest.approx(30.0)   # r 0.5: 2/a^2 - 2
    assert blue.k_s == pytest.approx((0.04 * 32 / 8,) * 3)
    point, spot = s.lights
    assert point.type == "point" and point.position == pytest.approx((2, 3, 2))
    assert point.intensity == pytest.approx(40 / math.pi) and point.attenuation == (0, 0, 1)
    d = np.array([1.2, -3.8, -1.0]) / np.linalg.norm([1.2, -3.8, -1.0])
    assert spot.type == "spot" and np.allclose(spot.direction, d, atol=1e-12)
    assert spot.cutoff == pytest.approx(math.degrees(0.45))
    # the camera: child of a rig rotated -0.4 rad about x, lifted by 0.5
    a = -0.4
    assert s.camera.eye == pytest.approx((0, 0.5 - 6 * math.sin(a), 6 * math.cos(a)))
    fwd = np.subtract(s.camera.target, s.camera.eye)
    assert fwd == pytest.approx((0, math.sin(a), -math.cos(a)))
    assert s.camera.fov_y == pytest.approx(math.degrees(0.8))
    assert (s.output.width, s.output.height) == (640, 480)                     # aspectRatio 4/3
    far_corner = max(np.linalg.norm(np.subtract(s.camera.eye, (x, y, z))) for x in (-3, 3) for y in (-0.8, 0.8)
                     for z in (-3, 3))
    assert far_corner < s.camera.far < 1.02 * far_corner + 0.2                  # infinite far: past the bounds


def test_gltf_with_bin_file_is_the_same_scene_as_glb(tmp_path, lit):
    other = load_scene(lit_scene().write(tmp_path / "lit.gltf"))
    a = load_scene(lit)
    assert [o.part for o in other.objects] == [o.part for o in a.objects]
    assert other.camera == a.camera and other.lights == a.lights


def test_mesh_parts_indexed_and_not_with_both_uv_sets(tmp_path):
    b = GltfBuilder()
    p, n, uv, f = quad(1.0)
    flat = f.reshape(-1)
    b.node(mesh=b.mesh(b.primitive(p, n, uv, uv * 0.5, faces=f), b.primitive(p[flat], n[flat], uv[flat])))
    path = b.write(tmp_path / "q.glb")
    m0 = load_mesh(path, part=(0, 0))
    m1 = load_mesh(path, part=(0, 1))
    assert m0.faces.tolist() == f.tolist() and len(m1.positions) == 6 and m1.faces.tolist() == [[0, 1, 2], [3, 4, 5]]
    assert np.allclose(m0.uvs, uv)                                              # v down in both
    assert np.allclose(m0.uvs2, uv * 0.5) and m1.uvs2 is None
    with pytest.raises(InputError, match=r"meshes\[0\]\.primitives\[5\]: no such primitive"):
        load_mesh(path, part=(0, 5))


def test_matrix_and_trs_nodes_give_the_same_world_matrix(tmp_path):
    sp, sn, suv, sf = uv_sphere(1.0, 8, 4)
    q = [0.0, math.sin(0.3), 0.0, math.cos(0.3)]
    r = np.array([[math.cos(0.6), 0, math.sin(0.6)], [0, 1, 0], [-math.sin(0.6), 0, math.cos(0.6)]])
    m = np.eye(4)
    m[:3, :3] = r @ np.diag([2.0, 1.0, 0.5])
    m[:3, 3] = (1, 2, 3)
    b = GltfBuilder()
    mesh = b.mesh(b.primitive(sp, sn, faces=sf))
    b.node(mesh=mesh, translation=[1, 2, 3], rotation=q, scale=[2, 1, 0.5])
    b.node(mesh=mesh, matrix=m.T.reshape(-1).tolist())                          # column-major
    child = b.node(root=False, mesh=mesh, translation=[0, 1, 0])
    b.node(children=[child], scale=[2, 2, 2])
    s = load_scene(b.write(tmp_path / "t.glb"))
    trs, mat, kid = (np.reshape(o.transform.matrix, (4, 4)) for o in s.objects)
    assert np.allclose(trs, m, atol=1e-12) and np.allclose(mat, m, atol=1e-12)
    assert np.allclose(kid[:3, 3], (0, 2, 0)) and np.allclose(kid[:3, :3], 2 * np.eye(3))
    assert s.camera.frame                                                       # no camera: framed


def test_toml_imports_gltf_objects_lights_and_a_named_camera(tmp_path, lit):
    toml = tmp_path / "s.toml"
    toml.write_text('[[objects]]\nprimitive = "box"\n[[gltf]]\npath = "lit.glb"\nlights = true\ncamera = "main"\n')
    s = load_scene(toml)
    assert len(s.objects) == 3 and s.objects[0].primitive.kind == "box" and s.objects[2].part == (0, 1)
    assert len(s.lights) == 2 and s.camera.eye == load_scene(lit).camera.eye and s.gltf == []
    toml.write_text('[[gltf]]\npath = "lit.glb"\n')
    s = load_scene(toml)
    assert s.lights == [] and s.camera.eye == (0, 0, 5)                          # scene's own camera, no lights
    toml.write_text('[[gltf]]\npath = "lit.glb"\ncamera = "side"\n')
    with pytest.raises(InputError) as e:
        load_scene(toml)
    assert str(e.value) == f"{toml}: gltf[0].camera: no camera 'side' (cameras: 0 'main')"


def test_cli_camera_picks_by_name_or_index_and_refuses_others(lit):
    assert load_scene(lit, camera="0").camera == load_scene(lit, camera="main").camera
    with pytest.raises(InputError, match=r"--camera: no camera '3'"):
        load_scene(lit, camera="3")


def test_camera_frame_fits_the_bounds(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('[camera]\neye = [1, 1, 1]\nframe = true\n[[objects]]\nprimitive = "sphere"\n'
                    'transform = {translate = [10, 0, 0], scale = 3}\n')
    s = load_scene(toml)
    plan = make_plan(s, AssetCache())
    c = plan.camera
    assert np.allclose(c.target, (10, 0, 0), atol=1e-6)
    view = np.subtract(c.target, c.eye)
    assert np.allclose(view / np.linalg.norm(view), -np.ones(3) / math.sqrt(3))   # direction kept
    half = math.radians(45) / 2                                                     # 640x480: vertical is smaller
    assert np.linalg.norm(view) == pytest.approx(1.05 * 3 / math.sin(half), rel=1e-3)
    assert c.near < np.linalg.norm(view) - 3 and c.far > np.linalg.norm(view) + 3


def test_unused_properties_are_one_warning_line_each(tmp_path):
    b = GltfBuilder()
    sp, sn, suv, sf = uv_sphere(1.0, 8, 4)
    mat = b.material(name="m", alphaMode="BLEND", occlusionTexture={"index": 0},
                     pbrMetallicRoughness={"metallicRoughnessTexture": {"index": 0}},
                     extensions={"KHR_materials_clearcoat": {"clearcoatFactor": 1}})
    prim = b.primitive(sp, sn, faces=sf, material=mat)
    prim["attributes"]["TANGENT"] = prim["attributes"]["POSITION"]
    b.node(mesh=b.mesh(prim))
    b.node(mesh=0)
    b.js["animations"] = [{"channels": [], "samplers": []}]
    b.js["extensionsUsed"] = ["KHR_materials_clearcoat"]
    s = load_scene(b.write(tmp_path / "w.glb"))
    lines = [w.split(": ", 1)[1] for w in s.warnings]
    assert lines == ["animations: not used", "extensionsUsed KHR_materials_clearcoat: extension not used",
                     "materials[*].occlusionTexture: not used",
                     "materials[*].pbrMetallicRoughness.metallicRoughnessTexture: not used",
                     "materials[*].extensions.KHR_materials_clearcoat: not used",
                     "materials[*].alphaMode: BLEND not used: drawn OPAQUE (alpha 1.0)",
                     "meshes[*].primitives[*].attributes.TANGENT: not used (tangents come from the uvs) (2 times)"]


def test_pbr_conversion_table():
    dielectric = pbr_to_phong((0.5, 0.5, 0.5), 0.0, 0.5)
    assert dielectric == {"k_a": (0.5,) * 3, "k_d": (0.5,) * 3, "k_s": pytest.approx((0.16,) * 3), "n_s": 30.0}
    metal = pbr_to_phong((1.0, 0.8, 0.2), 1.0, 1.0)
    assert metal["k_d"] == (0, 0, 0) and metal["n_s"] == 0 and metal["k_s"] == pytest.approx((0.25, 0.2, 0.05))
    assert pbr_to_phong((1, 1, 1), 0.0, 0.0)["n_s"] == 10000                       # a mirror: the largest n_s
    spec = pbr_to_phong((1, 1, 1), 0.0, 1.0, spec_factor=0.5, spec_color=(2.0, 1.0, 0.0))
    assert spec["k_s"] == pytest.approx((0.08 * 0.5 / 4, 0.04 * 0.5 / 4, 0.0))


def test_spot_exponent_fit_is_a_least_squares_minimum_and_reports_its_error():
    e, err = fit_spot_exponent(0.25, 0.45)
    a = np.linspace(0, 0.45, 512)
    target = spot_falloff(np.cos(a), math.cos(0.25), math.cos(0.45))
    sse = lambda x: ((np.cos(a) ** x - target) ** 2).sum()                       # noqa: E731
    assert sse(e) <= min(sse(0.95 * e), sse(1.05 * e))
    assert err == pytest.approx(np.abs(np.cos(a) ** e - target).max())
    assert 0.3 < err < 0.4                 # the hard edge at the cutoff: (cos 0.45)^e against 0


def test_textures_resolve_next_to_the_gltf_with_their_sampler(tmp_path):
    b = lit_scene(camera=False, spot=False)
    b.js["images"] = [{"uri": "tex%20a.png"}, {"uri": "data:image/png;base64,AAAA"}]
    b.js["samplers"] = [{"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33648}]
    b.js["textures"] = [{"source": 0, "sampler": 0}, {"source": 1}]
    b.js["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    b.js["materials"][0]["normalTexture"] = {"index": 1, "scale": 0.5}
    (tmp_path / "sub").mkdir()
    b.write(tmp_path / "sub" / "t.glb")
    toml = tmp_path / "s.toml"
    toml.write_text('[[gltf]]\npath = "sub/t.glb"\n')
    s = load_scene(toml)
    t = s.materials["t/blue"].texture
    assert (t.path, t.filter, t.wrap, t.colorspace) == ("sub/tex a.png", "nearest", ["clamp", "mirror"], "srgb")
    bump = s.materials["t/blue"].bump                                           # embedded: read from the file
    assert (bump.path, bump.kind, bump.scale) == ("sub/t.glb#images/1", "normal", 0.5)


def test_hostile_gltf_imports_are_one_line_errors(tmp_path):
    (tmp_path / "in").mkdir()
    outside = lit_scene().write(tmp_path / "lit.glb")
    toml = tmp_path / "in" / "s.toml"
    toml.write_text('[[gltf]]\npath = "../lit.glb"\n')
    with pytest.raises(InputError, match=r"gltf\[0\]\.path: path outside the scene folder"):
        load_scene(toml, restrict_paths=True)
    bad = outside.read_bytes()
    glb = bad[:12] + b"".join([bad[12:]] + [b"\0" * 8] * 20)
    (tmp_path / "in" / "many.glb").write_bytes(glb[:8] + len(glb).to_bytes(4, "little") + glb[12:])
    toml.write_text('[[gltf]]\npath = "many.glb"\n')
    with pytest.raises(InputError, match=r"GLB has more than 16 chunks"):
        load_scene(toml)
    g = lit_scene()
    g.js["buffers"][0]["uri"] = "/dev/zero"
    g.write(tmp_path / "in" / "dev.glb")
    toml.write_text('[[gltf]]\npath = "dev.glb"\n')
    with pytest.raises(InputError, match=r"buffers\[0\]\.uri '/dev/zero'.*not a regular file"):
        make_plan(load_scene(toml), AssetCache())
    g = lit_scene()
    g.js["nodes"][0]["children"] = [0]
    g.write(tmp_path / "in" / "cycle.glb")
    toml.write_text('[[gltf]]\npath = "cycle.glb"\n')
    with pytest.raises(InputError, match=r"nodes\[0\]: appears twice in the hierarchy"):
        load_scene(toml)


def test_transform_matrix_is_checked(tmp_path):
    toml = tmp_path / "s.toml"
    base = '[[objects]]\nprimitive = "box"\ntransform = {matrix = [%s]%s}\n'
    for m, extra, msg in [("1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,1,1", "", r"last row must be \[0, 0, 0, 1\]"),
                          ("1,0,0,0, 0,0,0,0, 0,0,1,0, 0,0,0,1", "", r"must be invertible"),
                          ("1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1", ", scale = 2", r"replaces translate, rotate and scale: leave those at their defaults")]:
        toml.write_text(base % (m, extra))
        with pytest.raises(InputError, match=r"objects\[0\]\.transform\.matrix: " + msg):
            load_scene(toml)


def test_make_plan_expands_the_imports_of_a_scene_built_in_code(lit):
    from wgpu_illum.scene.model import GltfImport, Scene
    scene = Scene(gltf=[GltfImport(path="lit.glb", lights=True)], base_dir=lit.parent)
    plan = make_plan(scene, AssetCache())
    assert len(plan.objects) == 2 and len(plan.lights) == 2 and scene.gltf and not scene.objects  # a copy


def test_the_committed_asset_is_what_the_builder_makes():
    from pathlib import Path
    asset = Path(__file__).resolve().parents[2] / "assets" / "scenes" / "lit.glb"
    assert asset.read_bytes() == lit_scene().glb(), "run: python tools/make_assets.py"


def test_orthographic_camera(tmp_path):
    b = lit_scene(camera=False, spot=False)
    cam = b.camera(name="top", type="orthographic", orthographic={"xmag": 4.0, "ymag": 3.0, "znear": 0.5, "zfar": 20})
    b.node(name="eye", camera=cam, translation=[0, 10, 0], rotation=[-math.sin(math.pi / 4), 0, 0, math.cos(math.pi / 4)])
    s = load_scene(b.write(tmp_path / "o.glb"))
    c = s.camera
    assert (c.type, c.height, c.near, c.far) == ("orthographic", 6.0, 0.5, 20.0) and s.viewer == "infinite"
    assert np.allclose(np.subtract(c.target, c.eye), (0, -1, 0), atol=1e-12) and np.allclose(c.up, (0, 0, -1), atol=1e-12)
    assert (s.output.width, s.output.height) == (640, 480)                     # xmag / ymag = 4/3


def test_a_light_map_uses_the_files_texcoord_1(tmp_path):
    """An object drawing one primitive (part) with a light-map material takes TEXCOORD_1 as its
    light-map uvs (no xatlas unwrap)."""
    from wgpu_illum.images.write import write_image
    b = GltfBuilder()
    p, n, uv, f = quad(1.0)
    b.node(mesh=b.mesh(b.primitive(p, n, uv, uv * 0.5 + 0.25, faces=f)))
    b.write(tmp_path / "q.glb")
    write_image(tmp_path / "lm.png", np.full((8, 8, 3), 0.5, np.float32))
    toml = tmp_path / "s.toml"
    toml.write_text('[materials.lm]\nlightmap = {path = "lm.png"}\n'
                    '[[objects]]\nmesh = "q.glb"\npart = [0, 0]\nmaterial = "lm"\n')
    plan = make_plan(load_scene(toml), AssetCache())
    assert np.allclose(plan.objects[0].mesh.uvs2, uv * 0.5 + 0.25)


def test_texture_transform_maps_the_uvs_as_the_extension_says(tmp_path):
    """KHR_texture_transform (offset, rotation, scale) becomes Texture.uv_transform, and the plan
    maps the mesh's uvs with it: a glTF uv (u, v) lands where the extension's matrix sends it,
    (v down in both conventions)."""
    from wgpu_illum.images.write import write_image
    from wgpu_illum.scene.gltf_convert import texture_transform
    off, rot, sc = (0.25, 0.5), 0.4, (2.0, 3.0)
    b = lit_scene(camera=False, spot=False)
    b.js["images"], b.js["textures"] = [{"uri": "t.png"}], [{"source": 0}]
    b.js["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {
        "index": 0, "extensions": {"KHR_texture_transform": {"offset": list(off), "rotation": rot, "scale": list(sc)}}}
    write_image(tmp_path / "t.png", np.full((4, 4, 3), 0.5, np.float32))
    s = load_scene(b.write(tmp_path / "tt.glb"))
    assert s.materials["tt/blue"].texture.uv_transform == texture_transform(off, rot, sc)
    plan = make_plan(s, AssetCache())
    gl_uv = uv_sphere(0.8)[2]                                       # the file's TEXCOORD_0 (v down)
    c, si = math.cos(rot), math.sin(rot)
    u, v = gl_uv[:, 0] * sc[0], gl_uv[:, 1] * sc[1]                 # the extension's GLSL: T R S
    want = np.c_[c * u - si * v + off[0], si * u + c * v + off[1]]
    got = plan.objects[0].mesh.uvs
    assert np.allclose(got, want, atol=1e-5)
    toml = tmp_path / "s.toml"
    toml.write_text('[materials.m]\ntexture = {path = "t.png", mapping = "planar", uv_transform = [1, 0, 0, 0, 1, 0]}\n')
    with pytest.raises(InputError, match=r"materials\.m\.texture\.uv_transform: needs mapping = 'mesh'"):
        load_scene(toml)


def test_embedded_image_errors_are_one_line(tmp_path):
    from wgpu_illum.scene.model import Material, Object, Scene, Texture
    lit_scene().write(tmp_path / "lit.glb")
    for path, msg in [("lit.glb#images/3", r"images\[3\]: no such image \(the file has 0\)")]:
        scene = Scene(base_dir=tmp_path, objects=[Object(primitive="box", material="m")],
                      materials={"m": Material(texture=Texture(path=path))})
        with pytest.raises(InputError, match=r"materials\.m\.texture\.path: glTF file .*lit\.glb: " + msg):
            make_plan(scene, AssetCache())
    b = lit_scene()
    b.js["images"] = [{"uri": "data:image/gif;base64,R0lG"}]
    b.write(tmp_path / "gif.glb")
    scene = Scene(base_dir=tmp_path, objects=[Object(primitive="box", material="m")],
                  materials={"m": Material(texture=Texture(path="gif.glb#images/0"))})
    with pytest.raises(InputError, match=r"images\[0\]: mimeType 'image/gif' is not read \(image/png or image/jpeg\)"):
        make_plan(scene, AssetCache())


_MALFORMED = {
    "an accessor index past the end": lambda js: js["meshes"][0]["primitives"][0]["attributes"].update(POSITION=999),
    "a bufferView index past the end": lambda js: js["accessors"][0].update(bufferView=999),
    "a count past the buffer": lambda js: js["accessors"][0].update(count=10**9),
    "a node that is a string": lambda js: js["nodes"].__setitem__(0, "x"),
    "a matrix of 2 numbers": lambda js: js["nodes"][0].update(matrix=[1, 2]),
    "a NaN matrix": lambda js: js["nodes"][0].update(matrix=[float("nan")] * 16),
    "a rotation of 1 number": lambda js: js["nodes"][0].update(rotation=[1]),
    "a colour that is a string": lambda js: js["extensions"]["KHR_lights_punctual"]["lights"][0].update(color="red"),
    "primitives null": lambda js: js["meshes"][0].update(primitives=None),
    "yfov of 4 rad": lambda js: js["cameras"][0]["perspective"].update(yfov=4.0),
}


@pytest.mark.parametrize("what", list(_MALFORMED))
def test_malformed_files_are_one_line_errors(tmp_path, what):
    b = lit_scene()
    _MALFORMED[what](b.js)
    path = b.write(tmp_path / "bad.glb")
    with pytest.raises(InputError) as e:
        make_plan(load_scene(path), AssetCache())
    assert "\n" not in str(e.value) and str(e.value).startswith(str(path))


def test_light_range_becomes_the_lights_range_window(tmp_path):
    """KHR_lights_punctual's range is honoured (docs/gltf.md: the light's range window) without a
    warning; one that is not a number > 0 is one warning line and no window."""
    b = lit_scene(camera=False)
    lights = b.js["extensions"]["KHR_lights_punctual"]["lights"]
    lights[0]["range"] = 7.5
    lights[1]["range"] = -2
    s = load_scene(b.write(tmp_path / "r.glb"))
    point, spot = s.lights
    assert point.range == 7.5 and spot.range is None
    assert [w.split(": ", 1)[1] for w in s.warnings if ".range:" in w] == [
        "KHR_lights_punctual.lights[*].range: -2 not used: glTF's range is a number > 0"]
    plan = make_plan(s, AssetCache())
    assert list(plan.lights["range"]) == [7.5, 0.0]


def test_an_emission_map_needs_mesh_uvs_one_line(tmp_path):
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "e.png").write_bytes(b"")
    (tmp_path / "s.toml").write_text('[materials.m]\nemission = 1\nemission_map = {path = "e.png"}\n'
                                     '[[objects]]\nmesh = "t.obj"\nmaterial = "m"\n')
    with pytest.raises(InputError) as e:
        make_plan(load_scene(tmp_path / "s.toml"), AssetCache())
    assert str(e.value).count("\n") == 0
    assert "materials.m.emission_map" in str(e.value) and "needs mesh uvs" in str(e.value)
