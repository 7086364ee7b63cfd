"""glTF import checked against the glTF 2.0 specification and KHR_lights_punctual (issue 16, part 3).

The files are our own, built in code, and reproduce what Khronos' samples exercise (docs/gltf.md,
"Checked against the spec"): glTF-Sample-Assets' Models/Cameras (a unit square seen by a
perspective camera, aspectRatio 1, yfov 0.7, and an orthographic one, xmag = ymag = 1, both at
(0.5, 0.5, 3)), the extension's own example lights.gltf (a directional light at an identity node,
a point light under a translation matrix, a spot with inner pi/4 and outer ~pi/2), that spot
under a rotated, scaled parent, and the spec's two example cameras.  Expected values are the spec's formulas:
the view matrix is the inverse of the camera node's global transform with the scale removed; the
projection matrices of the spec's "Projection Matrices" section (OpenGL clip depth in [-1, 1],
ours WebGPU's [0, 1], so our NDC depth is (theirs + 1) / 2); a light sits at its node's origin,
spot and directional lights point down its -Z.  Then the validator's rules a careless file
breaks: each is one warning line (a light value of the right shape outside its range, drawn as
the line says) or one error line (a reference out of range, a camera with no view to draw, a
value of the wrong shape)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.scene.files import load_scene
from wgpu_illum.scene.gltf_convert import fit_spot_exponent
from wgpu_illum.testing.gltf_files import GltfBuilder, lit_scene, quat_look


def _quat(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis) * math.sin(angle / 2)
    return [*a.tolist(), math.cos(angle / 2)]


def _rot(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _trs(t=(0, 0, 0), q=(0, 0, 0, 1), s=1.0):
    m = np.eye(4)
    m[:3, :3] = _rot(q) * s
    m[:3, 3] = t
    return m


def _square(b: GltfBuilder) -> int:
    """The Cameras sample's geometry: the unit square in z = 0 (two triangles, indexed)."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    return b.mesh(b.primitive(p, np.tile([0.0, 0.0, 1.0], (4, 1)), faces=np.array([[0, 1, 2], [1, 3, 2]])))


def _spec_perspective(a, y, n, f=None):
    t = math.tan(0.5 * y)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1], m[3, 2] = 1 / (a * t), 1 / t, -1.0
    m[2, 2], m[2, 3] = ((f + n) / (n - f), 2 * f * n / (n - f)) if f is not None else (-1.0, -2 * n)
    return m


def _spec_orthographic(r, t, n, f):
    return np.array([[1 / r, 0, 0, 0], [0, 1 / t, 0, 0], [0, 0, 2 / (n - f), (f + n) / (n - f)], [0, 0, 0, 1]])


def _ndc(m, p):
    c = m @ np.append(p, 1.0)
    return c[:3] / c[3]


# The camera node hangs under a parent rotated about (1, 1, 0) and scaled by 2 (the sample's
# cameras are at root nodes; a parent is what a careless importer gets wrong).
_PARENT = dict(t=(0.3, -0.2, 1.0), q=_quat((1, 1, 0), 0.4), s=2.0)


def _cameras_file(tmp_path, persp=None, ortho=None):
    b = GltfBuilder()
    b.node(mesh=_square(b), rotation=[-0.383, 0.0, 0.0, 0.92375])
    c0 = b.camera(type="perspective", perspective=persp or {"aspectRatio": 1.0, "yfov": 0.7, "zfar": 100,
                                                            "znear": 0.01})
    c1 = b.camera(type="orthographic", orthographic=ortho or {"xmag": 1.0, "ymag": 1.0, "zfar": 100, "znear": 0.01})
    n0 = b.node(root=False, camera=c0, translation=[0.5, 0.5, 3.0])
    n1 = b.node(root=False, camera=c1, translation=[0.5, 0.5, 3.0])
    b.node(children=[n0, n1], translation=list(_PARENT["t"]), rotation=_PARENT["q"], scale=[2.0, 2.0, 2.0])
    return b.write(tmp_path / "cameras.gltf")


def _camera_world():
    """The camera nodes' global transform with the scale removed (the spec's view matrix inverted)."""
    w = _trs(**_PARENT) @ _trs(t=(0.5, 0.5, 3.0))
    w[:3, :3] /= 2.0
    return w


def test_perspective_camera_view_and_projection_are_the_specs(tmp_path):
    path = _cameras_file(tmp_path)
    s = load_scene(path, camera="0")
    assert (s.output.width, s.output.height) == (640, 640)                      # aspectRatio 1
    plan = make_plan(s, AssetCache())
    assert np.allclose(plan.view, np.linalg.inv(_camera_world()), atol=1e-12)
    spec = _spec_perspective(1.0, 0.7, 0.01, 100.0)
    ours = plan.projection
    assert np.allclose(ours[[0, 1, 3]], spec[[0, 1, 3]], rtol=1e-12, atol=1e-12)
    for z in (-0.01, -0.5, -3.0, -60.0, -100.0):                                # depth: ours = (theirs + 1) / 2
        p = np.array([0.2, -0.1, 1.0]) * -z
        p[2] = z
        a, b = _ndc(ours, p), _ndc(spec, p)
        assert a[:2] == pytest.approx(b[:2], abs=1e-12) and a[2] == pytest.approx((b[2] + 1) / 2, abs=1e-9)


def test_infinite_perspective_keeps_the_specs_x_y_and_w_rows(tmp_path):
    path = _cameras_file(tmp_path, persp={"aspectRatio": 1.5, "yfov": 0.660593, "znear": 0.01})
    s = load_scene(path, camera="0")
    assert (s.output.width, s.output.height) == (640, 427)
    plan = make_plan(s, AssetCache())
    spec = _spec_perspective(640 / 427, 0.660593, 0.01)
    assert np.allclose(plan.projection[[0, 1, 3]], spec[[0, 1, 3]], rtol=1e-12, atol=1e-12)
    # the far plane stands in for infinity: every corner of the square lies in front of it
    corners = np.array([[x, y, 0] for x in (0, 1) for y in (0, 1)], float) @ _rot([-0.383, 0, 0, 0.92375]).T
    depth = np.array([_ndc(plan.projection @ plan.view, c)[2] for c in corners])
    assert s.camera.near == 0.01 and np.all((0.0 < depth) & (depth < 1.0))


def test_orthographic_camera_projection_is_the_specs(tmp_path):
    path = _cameras_file(tmp_path, ortho={"xmag": 1.5, "ymag": 1.0, "zfar": 40, "znear": 0.0})
    s = load_scene(path, camera="1")
    assert (s.output.width, s.output.height) == (640, 427) and s.viewer == "infinite"
    plan = make_plan(s, AssetCache())
    assert np.allclose(plan.view, np.linalg.inv(_camera_world()), atol=1e-12)
    spec = _spec_orthographic(640 / 427, 1.0, 0.0, 40.0)        # r = ymag x the output aspect (~xmag)
    for p in ([0.9, -0.7, -0.0], [-1.2, 0.4, -13.0], [0.3, 0.99, -40.0]):
        a, b = _ndc(plan.projection, np.array(p)), _ndc(spec, np.array(p))
        assert a[:2] == pytest.approx(b[:2], abs=1e-12) and a[2] == pytest.approx((b[2] + 1) / 2, abs=1e-12)
    assert plan.projection[0, 0] == pytest.approx(1 / 1.5, rel=2e-3)            # 1 / xmag up to 640 / 427's rounding


def test_a_toml_scene_fits_a_wider_gltf_frame_uncropped(tmp_path):
    """The spec: a viewer SHOULD NOT crop when the camera's aspect ratio and the viewport's differ.
    Ours keeps the vertical extent, so a narrower output widens it until the frame fits."""
    _cameras_file(tmp_path, persp={"aspectRatio": 2.0, "yfov": 0.7, "zfar": 100, "znear": 0.01})
    toml = tmp_path / "s.toml"
    toml.write_text('[output]\nwidth = 400\nheight = 400\n[[gltf]]\npath = "cameras.gltf"\ncamera = "0"\n')
    s = load_scene(toml)
    half_w = math.tan(math.radians(s.camera.fov_y) / 2)                         # the output is square
    assert half_w == pytest.approx(2.0 * math.tan(0.35), rel=1e-12)            # the glTF frame's half width
    assert [w.split(": ", 2)[2] for w in s.warnings if "aspectRatio" in w] == [
        f"aspectRatio 2 is wider than the output's 1: fov_y {s.camera.fov_y:.4g} degrees so that the frame "
        "fits uncropped"]
    toml.write_text('[output]\nwidth = 800\nheight = 400\n[[gltf]]\npath = "cameras.gltf"\ncamera = "0"\n')
    s = load_scene(toml)
    assert s.camera.fov_y == pytest.approx(math.degrees(0.7)) and not any("aspectRatio" in w for w in s.warnings)


def _lights_file(tmp_path, lights=None):
    """The extension's example lights.gltf (its spot under a rotated, scaled parent) and lights
    with every field absent but their type (and a range)."""
    b = GltfBuilder()
    b.node(mesh=_square(b))
    lights = lights or [{"type": "directional", "color": [1.0, 0.9, 0.7], "intensity": 3.0},
                        {"type": "point", "color": [1.0, 0.0, 0.0], "intensity": 20.0},
                        {"type": "spot", "color": [0.3, 0.7, 1.0], "intensity": 40.0,
                         "spot": {"innerConeAngle": 0.785398163397448, "outerConeAngle": 1.57079632679}},
                        {"type": "spot"}, {"type": "point", "range": 4.0}]
    idx = [b.light(**ld) for ld in lights]

    def at(i):
        return {"KHR_lights_punctual": {"light": idx[i]}}
    b.node(extensions=at(0))
    b.node(matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 22, 0, 1], extensions=at(1))
    if len(idx) > 2:
        inner = b.node(root=False, translation=[0.0, 1.0, 0.0], rotation=quat_look([0.0, -1.0, -1.0]),
                       extensions=at(2))
        b.node(children=[inner], translation=[1.0, 2.0, 3.0], rotation=_quat((0, 1, 0), math.pi / 2),
               scale=[3.0, 3.0, 3.0])
        b.node(extensions=at(3), translation=[0.0, 0.0, -2.0])
        b.node(extensions=at(4), scale=[5.0, 5.0, 5.0], translation=[1.0, 0.0, 0.0])
    return b.write(tmp_path / "lights.glb")


def test_lights_sit_at_their_nodes_and_point_down_minus_z(tmp_path):
    s = load_scene(_lights_file(tmp_path))
    sun, red, spot, plain_spot, ranged = s.lights
    assert sun.type == "directional" and sun.direction == pytest.approx((0, 0, -1))    # an identity node
    assert sun.color == pytest.approx((1.0, 0.9, 0.7)) and sun.intensity == pytest.approx(3.0 / math.pi)  # lux
    assert red.position == pytest.approx((0, 22, 0)) and red.intensity == pytest.approx(20.0 / math.pi)   # cd
    parent = _trs(t=(1.0, 2.0, 3.0), q=_quat((0, 1, 0), math.pi / 2), s=3.0)
    world = parent @ _trs(t=(0.0, 1.0, 0.0), q=quat_look([0.0, -1.0, -1.0]))
    d = world[:3, :3] @ [0.0, 0.0, -1.0]
    assert spot.position == pytest.approx(tuple(world[:3, 3]), abs=1e-12)      # (1, 5, 3): the parent's scale moves it
    assert spot.position == pytest.approx((1.0, 5.0, 3.0), abs=1e-12)
    assert spot.direction == pytest.approx(tuple(d / np.linalg.norm(d)), abs=1e-12)
    assert spot.direction == pytest.approx((-math.sqrt(0.5), -math.sqrt(0.5), 0.0), abs=1e-12)
    assert spot.cutoff == pytest.approx(math.degrees(1.57079632679))           # outer; inner fitted
    assert spot.exponent == pytest.approx(fit_spot_exponent(0.785398163397448, 1.57079632679)[0])
    assert spot.attenuation == (0, 0, 1) and spot.range is None                 # inverse square, range infinite
    # the defaults: color white, intensity 1, inner 0, outer pi/4; a range unscaled by its node
    assert plain_spot.color == (1, 1, 1) and plain_spot.intensity == pytest.approx(1 / math.pi)
    assert plain_spot.cutoff == pytest.approx(45.0) and plain_spot.direction == pytest.approx((0, 0, -1))
    assert plain_spot.exponent == pytest.approx(fit_spot_exponent(0.0, math.pi / 4)[0])
    assert ranged.range == 4.0 and ranged.position == pytest.approx((1, 0, 0))
    assert any("lights[*].spot: missing" in w for w in s.warnings)             # a spot needs its spot object


_SPOT = {"type": "spot", "intensity": 10.0, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}}

#: what a careless file does -> the one warning line it gets (after "glTF lights.glb: ")
_WARNED = {
    "inner >= outer": ({**_SPOT, "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.5}},
                       "KHR_lights_punctual.lights[*].spot.innerConeAngle: 0.6 outside [0, outerConeAngle 0.5): "
                       "drawn as 0"),
    "outer > pi/2": ({**_SPOT, "spot": {"outerConeAngle": 2.0}},
                     "KHR_lights_punctual.lights[*].spot.outerConeAngle: 2.0 outside (0, pi/2]: drawn as 1.5708"),
    "outer 0": ({**_SPOT, "spot": {"innerConeAngle": 0.0, "outerConeAngle": 0.0}},
                "KHR_lights_punctual.lights[*].spot.outerConeAngle: 0.0 outside (0, pi/2]: drawn as 0.785398"),
    "negative intensity": ({**_SPOT, "intensity": -3},
                           "KHR_lights_punctual.lights[*].intensity: -3 not used: glTF's intensity is a number "
                           ">= 0: drawn with the default 1"),
    "negative range": ({**_SPOT, "range": -1.0},
                       "KHR_lights_punctual.lights[*].range: -1.0 not used: glTF's range is a number > 0"),
    "colour above 1": ({**_SPOT, "color": [2.0, 0.5, 0.5]},
                       "KHR_lights_punctual.lights[*].color: [2.0, 0.5, 0.5] outside [0, 1]: drawn clamped to it"),
    "range on a directional light": ({"type": "directional", "range": 3.0},
                                     "KHR_lights_punctual.lights[*].range: not used: a directional light has no "
                                     "range"),
    "spot on a point light": ({"type": "point", "spot": {"outerConeAngle": 0.3}},
                              "KHR_lights_punctual.lights[*].spot: not used: a point light has no cone"),
    "unknown light type": ({"type": "area"}, "KHR_lights_punctual.lights[*].type: light type 'area' not used"),
}


@pytest.mark.parametrize("what", list(_WARNED))
def test_a_careless_light_is_one_warning_line(tmp_path, what):
    bad, line = _WARNED[what]
    base = {"type": "point", "intensity": 1.0}
    s = load_scene(_lights_file(tmp_path, [base, bad]))
    got = [w.split(": ", 1)[1] for w in s.warnings if "drawn as cutoff" not in w]
    assert got == [line]
    make_plan(s, AssetCache())                                                  # and it draws


def test_what_a_careless_light_is_drawn_with(tmp_path):
    lights = [_WARNED[k][0] for k in ("inner >= outer", "outer > pi/2", "negative intensity", "colour above 1")]
    s = load_scene(_lights_file(tmp_path, lights[:2]))
    assert s.lights[0].exponent == pytest.approx(fit_spot_exponent(0.0, 0.5)[0]) and s.lights[0].cutoff == \
        pytest.approx(math.degrees(0.5))
    assert s.lights[1].cutoff == pytest.approx(90.0)
    s = load_scene(_lights_file(tmp_path, lights[2:]))
    assert s.lights[0].intensity == pytest.approx(1 / math.pi) and s.lights[1].color == (1.0, 0.5, 0.5)


_CAM_WARNED = {
    "aspectRatio 0": ({"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 0}},
                      "cameras[*].perspective.aspectRatio: 0 not used: glTF's aspectRatio is a number > 0: the "
                      "output's aspect is used"),
    "both projections": ({"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1},
                          "orthographic": {"xmag": 1, "ymag": 1, "znear": 0, "zfar": 9}},
                         "cameras[*].orthographic: not used: the camera's type is perspective"),
    "unknown type": ({"type": "fisheye"},
                     "cameras[*].type: camera type 'fisheye' not used (perspective or orthographic): the camera is "
                     "skipped"),
}


@pytest.mark.parametrize("what", list(_CAM_WARNED))
def test_a_careless_camera_value_is_one_warning_line(tmp_path, what):
    cd, line = _CAM_WARNED[what]
    b = lit_scene(camera=False)
    b.node(camera=b.camera(**cd), translation=[0.0, 1.0, 6.0])
    s = load_scene(b.write(tmp_path / "c.glb"))
    assert [w.split(": ", 1)[1] for w in s.warnings if "drawn as cutoff" not in w] == [line]
    if what == "aspectRatio 0":
        assert (s.output.width, s.output.height) == (640, 480) and s.camera.fov_y == pytest.approx(
            math.degrees(0.7))
    if what == "unknown type":
        assert s.camera.frame                                                   # no camera left: the bounds framed


_ERRORS = {
    "a light index past the end": (lambda b: b.node(extensions={"KHR_lights_punctual": {"light": 7}}),
                                   r"nodes\[\d+\]\.extensions\.KHR_lights_punctual\.light: names no light \(got 7\)"),
    "a camera index past the end": (lambda b: b.node(camera=3), r"nodes\[\d+\]\.camera: names no camera \(got 3\)"),
    "yfov 0": (lambda b: _cam(b, "perspective", yfov=0.0, znear=0.1),
               r"cameras\[0\]\.perspective\.yfov: must be a number in \(0, pi\) \(radians\) \(got 0\)"),
    "yfov absent": (lambda b: _cam(b, "perspective", znear=0.1),
                    r"cameras\[0\]\.perspective\.yfov: must be a number in \(0, pi\) \(radians\) \(got null\)"),
    "znear 0 (perspective)": (lambda b: _cam(b, "perspective", yfov=0.7, znear=0.0),
                              r"cameras\[0\]\.perspective\.znear: must be a number > 0 \(got 0\)"),
    "zfar <= znear": (lambda b: _cam(b, "perspective", yfov=0.7, znear=2.0, zfar=1.0),
                      r"cameras\[0\]\.perspective\.zfar: must be a number > znear 2(\.0)? \(got 1(\.0)?\)"),
    "xmag 0": (lambda b: _cam(b, "orthographic", xmag=0.0, ymag=1.0, znear=0.0, zfar=9.0),
               r"cameras\[0\]\.orthographic\.xmag: must be a number other than 0 \(got 0\)"),
    "ortho without zfar": (lambda b: _cam(b, "orthographic", xmag=1.0, ymag=1.0, znear=0.0),
                           r"cameras\[0\]\.orthographic\.zfar: must be a number > znear 0(\.0)? \(got null\)"),
    "an intensity that is a string": (
        lambda b: b.js["extensions"]["KHR_lights_punctual"]["lights"][0].update(intensity="bright"),
        r"KHR_lights_punctual\.lights\[0\]\.intensity: must be a number >= 0 \(got 'bright'\)"),
}


def _cam(b, kind, **values):
    b.node(camera=b.camera(type=kind, **{kind: values}), translation=[0.0, 1.0, 6.0])


@pytest.mark.parametrize("what", list(_ERRORS))
def test_a_broken_reference_or_camera_is_one_error_line(tmp_path, what):
    make, pattern = _ERRORS[what]
    b = lit_scene(camera=False)
    make(b)
    path = b.write(tmp_path / "bad.glb")
    with pytest.raises(InputError) as e:
        load_scene(path)
    text = str(e.value)
    assert "\n" not in text and text.startswith(str(path)) and re.search(pattern, text), text

