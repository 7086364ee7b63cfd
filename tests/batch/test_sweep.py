"""Sweep files (batch/sweep.py, fields.py, keyframes.py): frames in product order, keyframes, and every
bad sweep refused before a frame renders, naming the frame and the field."""

import json
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.batch import sweep as sw
from wgpu_illum.batch.keyframes import interpolate
from wgpu_illum.core.errors import InputError

DEFAULT = Path(__file__).resolve().parents[2] / "assets" / "scenes" / "default.toml"


def write(tmp_path, body: str, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(f'scene = "{DEFAULT}"\n' + body)
    return p


def refused(tmp_path, body: str) -> str:
    with pytest.raises(InputError) as e:
        sw.load_sweep(write(tmp_path, body))
    return str(e.value)


def test_product_order_last_fastest_with_zip_and_linspace(tmp_path):
    s = sw.load_sweep(write(tmp_path, """
[output]
width = 64
height = 32
format = "exr"
[[vary]]
field = "lights[1].cutoff"
values = [10.0, 20.0, 30.0]
[[vary]]
field = "materials.gold.n_s"
linspace = [5, 80, 2]
[[vary]]
field = "camera.eye[0]"
values = [0.5, 1.5]
zip = true
"""))
    assert len(s) == 6 and s.format == "exr" and s.file_name(5) == "frame_000005.exr"
    got = [(f.scene.lights[1].cutoff, f.scene.materials["gold"].n_s, f.scene.camera.eye) for f in s.frames]
    assert got == [(c, n, (x, 2.2, 6.5)) for c in (10.0, 20.0, 30.0) for n, x in ((5.0, 0.5), (80.0, 1.5))]
    assert all(f.scene.output.width == 64 and f.scene.output.height == 32 for f in s.frames)
    assert s.frames[3].values == {"lights[1].cutoff": 20.0, "materials.gold.n_s": 80.0, "camera.eye[0]": 1.5}
    assert len({f.key for f in s.frames}) == 6                 # each frame its own key


def test_inline_scene_and_json(tmp_path):
    data = {"scene": {"objects": [{"primitive": "sphere"}], "camera": {"eye": [0, 0, 4]}},
            "vary": [{"field": "objects[0].primitive.radius", "values": [0.5, 1.0]},
                     {"field": "objects[0].transform.rotate[1]", "linspace": [0, 90, 3]}]}
    p = tmp_path / "s.json"
    p.write_text(json.dumps(data))
    s = sw.load_sweep(p)
    assert len(s) == 6 and s.base_dir == tmp_path
    assert s.frames[5].scene.objects[0].primitive.params == {"radius": 1.0}
    assert s.frames[5].scene.objects[0].transform.rotate == (0.0, 90.0, 0.0)


def test_keyframes_linear_and_catmull_rom(tmp_path):
    lin = interpolate([2, 6], [[0.0, 1.0], [4.0, 1.0]], 9, "linear")
    assert lin[0] == [0.0, 1.0] and lin[4] == [2.0, 1.0] and lin[8] == [4.0, 1.0]   # held outside the keys
    times, vals = [0, 3, 5, 9], [0.0, 3.0, 1.0, 2.0]
    cr = np.array(interpolate(times, vals, 10, "catmull-rom"))
    assert cr[times].tolist() == vals                             # passes through every key
    # C1: the one-sided slopes at key 3 (from a finer sampling) agree, both equal to m = (1 - 0) / (5 - 0)
    fine = np.array(interpolate([t * 1000 for t in times], vals, 10000, "catmull-rom"))
    left, right = (fine[3000] - fine[2999]) * 1000, (fine[3001] - fine[3000]) * 1000
    assert abs(left - 0.2) < 0.003 and abs(right - 0.2) < 0.003         # |f''| h / 2 < 0.002 here
    s = sw.load_sweep(write(tmp_path, """
[[vary]]
field = "camera.eye"
frames = 5
keyframes = [[0, [0, 2, 6]], [4, [6, 2, 0]]]
interpolation = "catmull-rom"
"""))
    assert [f.scene.camera.eye for f in s.frames][2] == (3.0, 2.0, 3.0)


@pytest.mark.parametrize("body, says", [
    ('[[vary]]\nfield = "lights[1].cutof"\nvalues = [1]', "vary[0].field: unknown field 'cutof' in lights[1] "
                                                         "(did you mean 'cutoff'?)"),
    ('[[vary]]\nfield = "camra.eye"\nvalues = [1]', "unknown field 'camra' at the top level (did you mean 'camera'?)"),
    ('[[vary]]\nfield = "materials.golden.n_s"\nvalues = [1]', "no 'golden' in materials (did you mean 'gold'?)"),
    ('[[vary]]\nfield = "lights[7].cutoff"\nvalues = [1]', "lights[7]: the base scene has 3 lights"),
    ('[[vary]]\nfield = "lights[0].cutoff"\nvalues = [1]', "unknown field 'cutoff' in lights[0]"),  # a point light
    ('[[vary]]\nfield = "camera.eye[3]"\nvalues = [1]', "camera.eye has no component [3]"),
    ('[[vary]]\nfield = "camera"\nvalues = [1]', "camera is a table"),
    ('[[vary]]\nfield = "lights[1].cutoff"\nvalues = [10, 95]', "frame 1 (lights[1].cutoff = 95): lights[1].cutoff: "
                                                                "must be in [0, 90] degrees or exactly 180"),
    ('[[vary]]\nfield = "camera.eye"\nvalues = [[0, 0.3, 0]]', "frame 0 (camera.eye = [0, 0.3, 0]): camera.target: "
                                                               "must differ from camera.eye"),
    ('[[vary]]\nfield = "objects[1].primitive.radius"\nlinspace = [1, 0, 2]',
     "frame 1 (objects[1].primitive.radius = 0): objects[1].primitive.radius: must be a finite number > 0"),
    ('[[vary]]\nfield = "lights[1].cutoff"\nvalues = ["x"]', "frame 0 (lights[1].cutoff = 'x'): lights[1].cutoff: "
                                                             "expected a number"),
    ('[[vary]]\nfield = "camera.fov_y"\nlinspace = [10, 20, 100]\n[[vary]]\nfield = "camera.near"\n'
     'linspace = [0.1, 0.2, 101]', f"the sweep has 10100 frames; at most {sw.MAX_FRAMES}"),
    ('[[vary]]\nfield = "camera.fov_y"\nlinspace = [10, 20, 3]\n[[vary]]\nfield = "camera.near"\n'
     'values = [0.1]\nzip = true', "must have the same number of values (got 3, 1)"),
    ('[[vary]]\nfield = "camera.fov_y"\nvalues = [1]\nzip = true', "the first [[vary]] has nothing before it"),
    ('[[vary]]\nfield = "camera.fov_y"\nvalues = [1]\nlinspace = [1, 2, 2]', "give exactly one of values, linspace"),
    ('[[vary]]\nfield = "camera.fov_y"\nvalus = [1]', "vary[0].valus: unknown field (did you mean 'values'?)"),
    ('[[vary]]\nfield = "camera.eye"\nframes = 3\nkeyframes = [[0, [1, 2, 3]], [0, [1, 2, 4]]]',
     "keyframes[1]: keyframe frames must increase"),
    ('[[vary]]\nfield = "camera.eye"\nframes = 3\nkeyframes = [[0, [1, 2, 3]]]\ninterpolation = "cubic"',
     "must be one of 'linear', 'catmull-rom'"),
    ('[output]\nformat = "jpg"', "output.format: must be one of 'png', 'exr'"),
    ('[output]\nwidht = 3', "output.widht: unknown field (did you mean 'width'?)"),
    ('varry = 1', "varry: unknown field (did you mean 'vary'?)"),
])
def test_bad_sweeps_refused_naming_frame_and_field(tmp_path, body, says):
    msg = refused(tmp_path, body)
    assert says in msg and "\n" not in msg and msg.startswith(str(tmp_path))
