"""Issue 13 ("Hostile files II"), row by row: build each hostile input in a temporary folder, run
``python -m wgpu_illum render ...`` (or the Python API) in a subprocess, and print a Markdown table of
what happens now: exit status, stderr (first line), wall time, the child's peak RSS (see HWM), the
test that covers the row, and the row's bound from the issue's "must" column checked (PASS/FAIL).
A script, not a test (CPU only; lavapipe's "GPU memory" is this process's memory):

    .venv/bin/python tools/hostile_rows.py [--rows 1,6,7]      # ~5 minutes on 2 cores

Each child has a 30 s time limit (a hang is a FAIL), except the light-map and image-bomb rows whose
bound is itself a time or memory figure (their limit is stated in the row)."""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from wgpu_illum.images import write as output
from wgpu_illum.images.write import read_image

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
HANG_S = 30.0
MIB = 1 << 20
TMP: Path = Path()                        # the run's temporary folder (set in main)
ROWS = []

@dataclass
class Res:
    rc: int
    out: str
    err: list
    wall: float
    rss: float                            # MiB

@dataclass
class Line:
    what: str
    res: Res | None
    check: str                            # "PASS ..." / "FAIL ..."

def row(num: int, test: str):
    def deco(fn):
        ROWS.append((num, test, fn))
        return fn
    return deco

def short(s: str, n: int = 160) -> str:
    s = s.replace(str(TMP), "<tmp>")
    return s if len(s) <= n else s[:n - 3] + "..."


#: Peak RSS: os.wait4's ru_maxrss keeps the pre-exec copy of this script's memory (Linux carries
#: maxrss across exec), so each Python child writes its own VmHWM (per address space, reset at exec)
#: and its waited-for children's maxrss to a file at exit; killed children have no figure.
HWM = ("import atexit, os, resource\n"
       "def _hwm():\n"
       "    k = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
       "    c = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
       "    open(os.environ['HOSTILE_RSS'], 'w').write(f'{k} {c}')\n"
       "atexit.register(_hwm)\n")
CLI = HWM + "import runpy, sys\nsys.argv[0] = 'wgpu_illum'\nrunpy.run_module('wgpu_illum', run_name='__main__', alter_sys=True)\n"

def run(args, timeout=HANG_S, env=None, preexec=None, during=None) -> Res:
    """One child, waited for with os.wait4; killed (its session) past ``timeout``."""
    rss_file = Path(tempfile.mktemp(dir=TMP, prefix="rss-"))
    env = {**(env or {}), "HOSTILE_RSS": str(rss_file)}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        p = subprocess.Popen([str(a) for a in args], stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                             env={**os.environ, **ENV, **(env or {})}, preexec_fn=preexec,
                             start_new_session=True, cwd=TMP)
        if during:
            during(p)
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                rc = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() - t0 > timeout:
                os.killpg(p.pid, signal.SIGKILL)
                _, status, ru = os.wait4(p.pid, 0)
                rc = "hang"
                break
            time.sleep(0.005)
        wall = time.monotonic() - t0
        p.returncode = -1 if rc == "hang" else rc      # Popen must not wait for it again
        out.seek(0), err.seek(0)
        try:
            rss = max(map(int, rss_file.read_text().split())) / 1024
            rss_file.unlink()
        except (OSError, ValueError):
            rss = float("nan")
        return Res(rc, out.read().decode(errors="replace"), err.read().decode(errors="replace").splitlines(),
                   wall, rss)

def render(scene, out="o.png", *extra, **kw) -> Res:
    return run([PY, "-c", CLI, "render", scene, "-o", out, "--quiet", "--size", "64x48", *extra], **kw)

def expect(r: Res, rc=2, lines=1, has=(), lacks=(), wall=None, rss=None, extra=()) -> str:
    """The row's bound: exit status, stderr line count, phrases, wall and RSS limits, extra checks."""
    text = "\n".join(r.err)
    checks = [(r.rc == rc, f"exit {rc}")]
    checks += [(len(r.err) == lines, f"{lines} stderr line{'s' * (lines != 1)}")] if lines is not None else []
    checks += [(h in text, repr(h)) for h in has] + [(h not in text, f"no {h!r}") for h in lacks]
    checks += [(r.wall < wall, f"< {wall:g} s")] if wall is not None else []
    checks += [(r.rss < rss, f"RSS < {rss:.0f} MiB")] if rss is not None and r.rss == r.rss else []
    bad = [d for ok, d in checks + list(extra) if not ok]
    if bad:
        return f"FAIL: not {'; '.join(bad)} (got exit {r.rc}, {len(r.err)} lines, {r.wall:.1f} s, {r.rss:.0f} MiB)"
    return "PASS: " + ", ".join(d for _, d in checks + list(extra))


# ----- input builders ----------------------------------------------------------------------------

LIGHTS = ('ambient = [0.2, 0.2, 0.2]\n[camera]\neye = [0.0, 0.5, 3.0]\ntarget = [0.0, 0.0, 0.0]\n'
          '[[lights]]\ntype = "point"\nposition = [2.0, 3.0, 2.0]\n')

def scene(name: str, objects: str, materials: str = "") -> Path:
    folder = TMP / name
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "s.toml"
    p.write_text(LIGHTS + materials + objects)
    return p

def obj(spec: str, material: str = "") -> str:
    mat = f'material = "{material}"\n' if material else ""
    return f"[[objects]]\n{mat}{spec}\n"

def mat(name: str, table: str, path, more: str = "") -> str:
    return f'[materials.{name}]\n[materials.{name}.{table}]\npath = "{path}"\n{more}'

def image(path: Path, data: np.ndarray, fmt=oiio.UINT8) -> Path:
    h, w, c = data.shape
    o = oiio.ImageOutput.create(str(path))
    o.open(str(path), oiio.ImageSpec(w, h, c, fmt))
    o.write_image(data)
    o.close()
    return path

def gltf(path: Path, uvs_uri: str) -> Path:
    """A tetrahedron: positions and indices inline, TEXCOORD_0 in a buffer at ``uvs_uri``."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32).tobytes()
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.uint16).tobytes()
    import base64
    js = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
          "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 2}, "indices": 1}]}],
          "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(v + f).decode(),
                       "byteLength": len(v + f)}, {"uri": uvs_uri, "byteLength": 32}],
          "bufferViews": [{"buffer": 0, "byteLength": len(v)},
                          {"buffer": 0, "byteOffset": len(v), "byteLength": len(f)},
                          {"buffer": 1, "byteLength": 32}],
          "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                         "min": [0, 0, 0], "max": [1, 1, 1]},
                        {"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"},
                        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}]}
    path.write_text(json.dumps(js))
    return path

def glb(path: Path, pad_bytes: int) -> Path:
    """A one-triangle GLB followed by ``pad_bytes`` of empty 8-byte chunks."""
    binary = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes() + struct.pack("<3H2x", 0, 1, 2)
    js = json.dumps({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
                     "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
                     "buffers": [{"byteLength": len(binary)}],
                     "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
                     "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                                    "min": [0, 0, 0], "max": [1, 1, 0]},
                                   {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]}).encode()
    js += b" " * (-len(js) % 4)
    body = (struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(binary), b"BIN\0") + binary
            + bytes(pad_bytes - pad_bytes % 8))
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return path

def leftovers(folder: Path) -> list:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(output.TEMP_PREFIX))

def sphere_lm(name: str, seg: int, rings: int) -> Path:
    folder = TMP / name
    folder.mkdir(parents=True, exist_ok=True)
    image(folder / "lm.exr", np.full((16, 16, 3), 0.5, np.float32), oiio.FLOAT)
    return scene(name, obj(f'primitive = {{ kind = "sphere", segments = {seg}, rings = {rings} }}', "m"),
                 mat("m", "lightmap", "lm.exr"))


# ----- the rows --------------------------------------------------------------------------------

@row(1, "tests/images/test_hostile_outputs.py::test_short_write_under_a_file_size_limit_keeps_the_old_file")
def row1():
    lines, s = [], scene("r1", obj('primitive = "sphere"'))
    for ext in ("png", "exr"):
        out = TMP / "r1" / f"old.{ext}"
        out.write_bytes(b"the old image")
        lim = 16 * 1024
        r = render(s, out, "--size", "512x512",
                   preexec=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (lim, lim)))
        lines.append(Line(f"{ext.upper()} 512x512 under RLIMIT_FSIZE 16 KiB, old file present", r, expect(
            r, 5, extra=[(out.read_bytes() == b"the old image", "old file intact"),
                         (not leftovers(out.parent), "no temp file left")])))
    return lines

@row(2, "tests/mesh/test_mesh_sidefiles.py::test_gltf_buffer_outside_the_folder_is_refused_in_restricted_mode, "
        "::test_gltf_buffer_device_is_refused_in_every_mode")
def row2():
    lines, f = [], TMP / "r2"
    (f / "outside").mkdir(parents=True)
    (f / "outside" / "secret.bin").write_bytes(np.full(8, 0.75, np.float32).tobytes())
    s = scene("r2/scene", obj('mesh = "m.gltf"'))
    (s.parent / "secret.bin").write_bytes(np.full(8, 0.25, np.float32).tobytes())    # the decoy
    (s.parent / "zero").write_bytes(np.full(8, 0.25, np.float32).tobytes())
    for uri, restrict in (("../outside/secret.bin", True), ("/dev/zero", True), ("/dev/zero", False)):
        gltf(s.parent / "m.gltf", uri)
        r = render(s, "o.png", *(["--restrict-paths"] if restrict else []))
        lines.append(Line(f"glTF buffer uri {uri} (decoy inside){' --restrict-paths' if restrict else ''}", r,
                          expect(r, 2, has=(["outside"] if restrict else ["not a regular file"]), rss=1024)))
    return lines

@row(3, "tests/mesh/test_mesh_sidefiles.py::test_obj_mtllib_fifo_is_refused_without_blocking")
def row3():
    s = scene("r3", obj('mesh = "m.obj"'))
    os.mkfifo(s.parent / "m.mtl")
    (s.parent / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    r = render(s)
    return [Line("OBJ with mtllib naming a FIFO in the scene folder", r, expect(r, 2, has=["not a regular file"]))]

@row(4, "tests/images/test_hostile_outputs.py::test_fifo_texture_is_not_a_regular_file")
def row4():
    s = scene("r4", obj('primitive = "sphere"', "m"), mat("m", "texture", "t.png"))
    os.mkfifo(s.parent / "t.png")
    r = render(s)
    return [Line("a FIFO as a texture", r, expect(r, 2, has=["not a regular file"]))]

@row(5, "tests/mesh/test_lightmap_unwrap.py::test_xatlas_crash_is_one_input_error")
def row5():
    r = render(sphere_lm("r5", 8, 256))
    return [Line("light map on sphere segments=8 rings=256", r, expect(r, 2, has=["light-map unwrapping failed"]))]

@row(6, "tests/mesh/test_lightmap_unwrap.py::test_65k_triangles_within_the_bound, ::test_cache_hit_skips_xatlas")
def row6():
    lines = []
    for seg, rings, bound in ((256, 128, 5.0), (1024, 490, 60.0)):
        n = 2 * seg * (rings - 1)
        s = sphere_lm(f"r6_{seg}", seg, rings)
        base = render(scene(f"r6_{seg}_plain", obj(f'primitive = {{ kind = "sphere", segments = {seg}, '
                                                   f'rings = {rings} }}')), timeout=300)
        first = render(s, timeout=300)
        cached = render(s, timeout=300)
        done = [float(m.group(1)) for m in (re.search(r"done in ([\d.]+) s", e) for e in first.err) if m]
        unwrap = done[0] if done else first.wall - cached.wall
        how = "its 'done in' line" if done else "first - cached wall"
        files = list((CACHE / "lightmap-uvs").glob("*")) if (CACHE / "lightmap-uvs").is_dir() else []
        lines.append(Line(f"{n} triangles, no light map (baseline)", base, expect(base, 0, lines=0, wall=300)))
        lines.append(Line(f"{n} triangles, light map, first (unwrap {unwrap:.1f} s from {how})", first, expect(
            first, 0, lines=None, extra=[(unwrap < bound, f"unwrap < {bound:g} s")])))
        lines.append(Line(f"{n} triangles, light map, second (cached; {cached.wall - base.wall:+.1f} s over the "
                          "baseline)", cached, expect(cached, 0, lines=0, extra=[(bool(files), "a cache file exists")])))
        env = {"WGPU_ILLUM_CACHE_DIR": str(TMP / f"r6api_{seg}")}
        for k, limit in (("first", bound), ("cached", 0.5)):
            r = run([PY, "-c", HWM + UNWRAP, seg, rings], env=env, timeout=300)
            t = float(r.out.split()[-1]) if r.rc == 0 else float("nan")
            lines.append(Line(f"{n} triangles, with_lightmap_uvs() alone, {k} process: {t:.2f} s", r,
                              expect(r, 0, lines=None, extra=[(t < limit, f"< {limit:g} s")])))
    return lines

UNWRAP = """
import sys, time
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.mesh.lightmap_uv import with_lightmap_uvs
m = make_primitive("sphere", {"segments": int(sys.argv[1]), "rings": int(sys.argv[2])})
t = time.perf_counter()
with_lightmap_uvs(m)
print(f"{time.perf_counter() - t:.3f}")
"""

@row(7, "tests/maps/test_image_limits.py::test_peak_memory_of_a_4096_texture, ::test_memory_budget_from_the_header")
def row7():
    lines = []
    for n in (4096, 8192, 16384):
        f = TMP / f"r7_{n}"
        f.mkdir()
        image(f / "z.png", np.zeros((n, n, 1), np.uint8))
        kb = (f / "z.png").stat().st_size / 1024
        s = scene(f"r7_{n}", obj('primitive = "sphere"', "m"), mat("m", "texture", "z.png"))
        r = render(s, "o.png", "--size", "32x32", timeout=120)
        texel = n * n / MIB                 # 1 channel, uint8: the stored precision
        bound = 1.5 * texel + 300
        refused = n == 16384 and r.rc == 2                 # the budget may refuse it from the header
        lines.append(Line(f"{n}^2 PNG of zeros, 1 channel ({kb:.0f} KB; {texel:.0f} MiB of uint8 texels, "
                          f"{16 * texel:.0f} MiB as rgba32float)", r,
                          expect(r, 2 if refused else 0, lines=1 if refused else None, rss=bound,
                                 has=["budget"] if refused else [])))
    base = render(scene("r7_base", obj('primitive = "sphere"')), "o.png", "--size", "32x32")
    lines.append(Line("(for scale: the same render with no texture)", base, "info"))
    return lines

@row(8, "tests/maps/test_envmap.py::test_materials_with_one_environment_share_its_conversion, "
        "::test_the_image_budget_counts_the_cube")
def row8():
    f = TMP / "r8"
    f.mkdir()
    image(f / "eq.exr", np.random.default_rng(8).random((128, 256, 3), dtype=np.float32), oiio.FLOAT)
    env = '[materials.{0}]\n[materials.{0}.env]\nequirect = "../r8/eq.exr"\nsize = 4096\n'
    res = {}
    for k in (1, 3):
        objs = "".join(obj(f'primitive = "sphere"\n[objects.transform]\ntranslate = [{i - 1}.0, 0.0, 0.0]',
                           f"m{i}") for i in range(k))
        res[k] = render(scene(f"r8_{k}", objs, "".join(env.format(f"m{i}") for i in range(k))), timeout=180)
    one, three = res[1], res[3]
    small = render(TMP / "r8_3" / "s.toml", env={"WGPU_ILLUM_IMAGE_BUDGET_MIB": "1024"})
    return [Line("equirect 256x128, size = 4096, one material", one, expect(one, 0, lines=0)),
            Line("the same in three materials", three, expect(
                three, 0, lines=0, extra=[(three.rss < 1.1 * one.rss + 64, "RSS < 1.1 x one material's + 64 MiB"),
                                          (three.wall < 1.5 * one.wall + 2, "wall < 1.5 x one material's + 2 s")])),
            Line("the three materials, WGPU_ILLUM_IMAGE_BUDGET_MIB=1024 (the cube: 1536 MiB)", small,
                 expect(small, 2, has=["budget"]))]

@row(9, "tests/maps/test_image_limits.py::test_texels_outside_the_map_kinds_range_are_refused")
def row9():
    lines = []
    for v in (1e38, -1.0):
        f = TMP / f"r9_{v:g}"
        f.mkdir()
        data = np.full((4, 4, 3), 0.5, np.float32)
        data[1, 2, 0] = v
        image(f / "t.exr", data, oiio.FLOAT)
        s = scene(f"r9_{v:g}", obj('primitive = "sphere"', "m"), mat("m", "texture", "t.exr"))
        r = render(s)
        lines.append(Line(f"EXR base texture with one texel {v:g}", r, expect(r, 2, has=["[0, 256]"])))
    return lines

@row(10, "tests/mesh/test_mesh_sidefiles.py::test_glb_chunk_count_is_bounded")
def row10():
    lines = []
    for mb in (10, 100):
        s = scene(f"r10_{mb}", obj('mesh = "pad.glb"'))
        glb(s.parent / "pad.glb", mb * 1000 * 1000)
        r = render(s)
        lines.append(Line(f"GLB padded with {mb} MB of empty 8-byte chunks", r, expect(r, 2, has=["chunks"], wall=10)))
    return lines

@row(11, "tests/images/test_hostile_outputs.py::test_cli_refuses_a_folder_output_before_any_gpu_work")
def row11():
    s = scene("r11", obj('primitive = "sphere"'))
    (s.parent / "out.png").mkdir()
    r = render(s, s.parent / "out.png", "--size", "1024x1024")
    return [Line("output path is a folder", r, expect(r, 2, has=["is a folder"]))]

@row(12, "tests/images/test_hostile_outputs.py::test_longest_name_the_folder_takes_is_written, "
         "::test_a_name_too_long_is_refused_before_rendering")
def row12():
    s = scene("r12", obj('primitive = "sphere"'))
    name_max = os.pathconf(s.parent, "PC_NAME_MAX")
    ok_out, long_out = s.parent / ("x" * 240 + ".png"), s.parent / ("y" * (name_max - 3) + ".png")
    r1, r2 = render(s, ok_out), render(s, long_out)
    return [Line("244-character output file name", r1, expect(r1, 0, lines=0, extra=[
                (ok_out.is_file(), "file written"), (not leftovers(s.parent), "no temp file left")])),
            Line(f"{name_max + 1}-character output file name", r2, expect(r2, 2, has=["file name too long"]))]

@row(13, "tests/images/test_output.py::test_sigkill_mid_write_keeps_existing_file, "
         "tests/images/test_hostile_outputs.py::test_stale_temporary_files_are_removed_and_live_ones_kept")
def row13():
    s = scene("r13", obj('primitive = "sphere"'))
    target = s.parent / "big.exr"
    size = ["--size", "1536x1536"]
    cal = run([PY, "-c", CLI, "render", s, "-o", target, *size])
    write_s = float(re.search(r"write (\d+) ms", "\n".join(cal.err)).group(1)) / 1e3
    original = target.read_bytes()
    intact, killed, walls = 0, 0, []

    def kill_in_write(delay):
        def during(p):
            t0, before = time.monotonic(), set(leftovers(s.parent))
            while not set(leftovers(s.parent)) - before and p.poll() is None and time.monotonic() - t0 < HANG_S:
                time.sleep(0.001)
            time.sleep(delay)
            os.kill(p.pid, signal.SIGKILL)
        return during

    for i in range(12):
        r = render(s, target, *size, during=kill_in_write(write_s * i / 12))
        walls.append(r.wall)
        killed += r.rc == -signal.SIGKILL
        intact += target.read_bytes() == original or _reads(target, 1536)
    left = leftovers(s.parent)
    old = time.time() - 2 * output.STALE_TEMP_SECONDS        # as if two minutes had passed
    for n in left:
        os.utime(s.parent / n, (old, old))
    nxt = render(s, s.parent / "next.png")
    after = leftovers(s.parent)
    what = (f"SIGKILL 0..{write_s:.2f} s into a {write_s:.2f} s EXR write, 12 tries: {killed} killed, "
            f"target intact {intact}/12, {len(left)} temp files left; then a write after 2 min")
    return [Line(what, nxt, expect(nxt, 0, lines=0, extra=[
        (intact == 12, "target intact 12/12"), (not after, f"next write leaves 0 temp files (left {len(after)})")]))]

def _reads(path: Path, n: int) -> bool:
    try:
        return read_image(path).shape[:2] == (n, n)
    except Exception:                                      # unreadable: not intact
        return False

@row(14, "tests/images/test_hostile_outputs.py::test_ctrl_c_during_a_render_is_one_line_and_status_130, "
         "::test_ctrl_c_during_the_write_leaves_no_temporary_file")
def row14():
    lines = []
    s = sphere_lm("r14", 1024, 490)                          # not cached: the unwrap takes seconds
    big = scene("r14b", obj('primitive = "sphere"'))
    sent = []

    def sigint_when(cond):
        def during(p):
            t0 = time.monotonic()
            while not cond() and p.poll() is None and time.monotonic() - t0 < HANG_S:
                time.sleep(0.005)
            time.sleep(0.3)
            os.kill(p.pid, signal.SIGINT)
            sent.append(time.monotonic() - t0)
        return during
    for what, sc, args, cond in (
            ("SIGINT during the light-map unwrap (1M triangles)", s, [], lambda: _unwrapping(s.parent)),
            ("SIGINT during the write of a 4096x4096 PNG", big, ["--size", "4096x4096"],
             lambda: bool(leftovers(big.parent)))):
        out = sc.parent / "o.png"
        r = render(sc, out, *args, env={"WGPU_ILLUM_CACHE_DIR": str(TMP / "r14cache")}, during=sigint_when(cond))
        lines.append(Line(f"{what}: sent at {sent[-1]:.1f} s", r, expect(r, 130, has=["interrupted"], extra=[
            (not leftovers(sc.parent), "no temp file left"), (not out.exists(), "no output"),
            (not _unwrapping(sc.parent), "no unwrap child left")])))
    return lines

def _unwrapping(folder: Path) -> bool:
    """Whether an unwrap worker process is running (any of ours: this script runs one at a time)."""
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if b"unwrap_worker" in Path(f"/proc/{pid}/cmdline").read_bytes():
                return True
        except OSError:
            pass
    return False

@row(15, "tests/images/test_hostile_outputs.py::test_truncated_png_texture_gives_only_our_line")
def row15():
    s = scene("r15", obj('primitive = "sphere"', "m"), mat("m", "texture", "trunc.png"))
    (s.parent / "trunc.png").write_bytes((ROOT / "assets/textures/checker.png").read_bytes()[:2000])
    r = render(s)
    return [Line("truncated PNG texture", r, expect(r, 2, lacks=["libpng"]))]

@row(16, "tests/mesh/test_mesh_sidefiles.py::test_binary_stl_count_must_match_its_size")
def row16():
    s = scene("r16", obj('mesh = "m.stl"'))
    tri = struct.pack("<12fH", *([0.0] * 3 + [0, 0, 0, 1, 0, 0, 0, 1, 0]), 0)
    (s.parent / "m.stl").write_bytes(bytes(80) + struct.pack("<I", 2**32 - 1) + tri)
    r = render(s)
    return [Line("binary STL claiming 2^32-1 triangles (one present)", r,
                 expect(r, 2, has=["m.stl"], lacks=["charset_normalizer", "No module"]))]

@row(17, "tests/mesh/test_mesh_sidefiles.py::test_obj_bad_face_index_is_refused_with_its_line")
def row17():
    s = scene("r17", obj('mesh = "m.obj"'))
    (s.parent / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    r = render(s)
    return [Line("OBJ with `f 0 1 2` on line 4", r, expect(r, 2, has=["line 4"]))]

@row(18, "tests/mesh/test_mesh_sidefiles.py::test_mesh_without_extension_names_the_formats")
def row18():
    lines = []
    for name, path in (("no extension", "mesh"), ("/etc/passwd", "/etc/passwd")):
        s = scene(f"r18_{len(lines)}", obj(f'mesh = "{path}"'))
        if path == "mesh":
            (s.parent / "mesh").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
        r = render(s)
        lines.append(Line(f"mesh path with {name}" if path == "mesh" else "mesh = /etc/passwd", r,
                          expect(r, 2, has=[path.rsplit("/", 1)[-1], "obj, ply, stl"], lacks=["'.'"])))
    return lines

@row(19, "tests/mesh/test_mesh_sidefiles.py::test_gltf_buffer_outside_the_folder_is_refused_in_restricted_mode, "
         "::test_gltf_buffer_fifo_and_missing")
def row19():
    lines = []
    for uri, restrict in (("../outside/missing.bin", False), ("../s.toml", True)):
        s = scene(f"r19_{int(restrict)}/in", obj('mesh = "m.gltf"'))
        gltf(s.parent / "m.gltf", uri)
        r = render(s, "o.png", *(["--restrict-paths"] if restrict else []))
        lines.append(Line(f"glTF buffer uri {uri}{' --restrict-paths' if restrict else ''}", r, expect(
            r, 2, has=["scene folder"] if restrict else ["not found"], lacks=["FilePathResolver", "allow_anywhere"])))
    return lines

@row(20, "tests/cli/test_api_parity.py::test_empty_scene_renders_with_a_warning")
def row20():
    s = TMP / "r20.toml"
    s.write_text("")
    r = render(s, TMP / "r20.png")
    return [Line("an empty scene file", r, expect(r, 0, has=["warning", "no objects"], extra=[
        ((TMP / "r20.png").is_file(), "image written")]))]

API = r"""
import sys, warnings, numpy as np, wgpu_illum as wi
from wgpu_illum.images.write import read_image
def item(name, fn):
    try:
        print(f"{name}\tok\t{fn()}")
    except Exception as e:
        print(f"{name}\t{type(e).__name__}\t{str(e).splitlines()[0][:150]}")
item("Output(background=(r, g, b))", lambda: (wi.Scene(output=wi.Output(background=(1.0, 0.5, 0.25))).validate(),
     wi.Scene(output=wi.Output(background=(1.0, 0.5, 0.25))).output.background)[1])
item('Object(primitive="sphere")', lambda: wi.Scene(objects=[wi.Object(primitive="sphere")]).validate() or "validates")
item("write_image of (H, W, 3)", lambda: read_image(wi.write_image(sys.argv[1], np.ones((5, 7, 3), np.float32))).shape)
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    item("wi.render(wi.Scene()) (no objects)", lambda: (wi.render(wi.Scene(output=wi.Output(width=8, height=6))).shape,
         [str(x.message) for x in w] or "no Python warning"))
"""

def api_parity():
    r = run([PY, "-c", HWM + API, TMP / "api.png"], timeout=60)
    items = [ln.split("\t") for ln in r.out.splitlines() if ln.count("\t") == 2]
    chk = run([PY, "-c", CLI, "check", ROOT / "assets/scenes/default.toml", "--size", "48x32"], timeout=60)
    items.append(["`wgpu-illum check` final line", f"exit {chk.rc}", (chk.out.splitlines() or [""])[-1]])
    r20 = run([PY, "-c", CLI, "render", TMP / "r20.toml", "-o", TMP / "r20b.png", "--quiet"])
    items.append(["empty scene file, command line", f"exit {r20.rc}", " / ".join(r20.err) or "(no stderr)"])
    return items, r.err

def main() -> int:
    global TMP, CACHE, ENV
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", help="comma-separated row numbers (default: all)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    a = ap.parse_args()
    wanted = {int(x) for x in a.rows.split(",")} if a.rows else None
    TMP = Path(tempfile.mkdtemp(prefix="hostile-rows-")).resolve()
    CACHE = TMP / "cache"
    ENV = {"WGPU_ILLUM_CACHE_DIR": str(CACHE), "XDG_RUNTIME_DIR": "/tmp"}
    t0 = time.monotonic()
    print("| # | input | now: exit, message | wall s | peak RSS MiB | test | bound checked |")
    print("|---|---|---|---|---|---|---|")
    fails = 0
    for num, test, fn in ROWS:
        if wanted and num not in wanted:
            continue
        missing = _missing(test)
        try:
            lines = fn()
        except Exception as e:                          # a broken row is a FAIL, not the end of the table
            lines = [Line("(the row's script failed)", None, f"FAIL: {type(e).__name__}: {short(str(e), 120)}")]
        for ln in lines:
            r = ln.res
            now = "-" if r is None else f"{r.rc}, " + (short(r.err[0]).replace("|", "\\|") if r.err else "(no stderr)") \
                + (f" (+{len(r.err) - 1} lines)" if r and len(r.err) > 1 else "")
            fails += ln.check.startswith("FAIL")
            print(f"| {num} | {ln.what} | {now} | {'' if r is None else f'{r.wall:.2f}'} | "
                  f"{'' if r is None or r.rss != r.rss else f'{r.rss:.0f}'} | `{test}`{' (MISSING: ' + str(missing) + ')' if missing else ''} "
                  f"| {ln.check} |", flush=True)
    if not wanted:
        items, err = api_parity()
        print("\nAPI parity:\n")
        for name, status, value in items:
            print(f"- {name}: {status}: {short(value)}")
        if err:
            print(f"- (API child stderr: {short(' / '.join(err))})")
    print(f"\n{fails} FAIL; total {time.monotonic() - t0:.0f} s (temporary folder {TMP}"
          f"{'' if a.keep else ', removed'})")
    if not a.keep:
        shutil.rmtree(TMP, ignore_errors=True)
    return 1 if fails else 0

def _missing(spec: str) -> list:
    """The tests of 'file::a, ::b, other::c' that are not defined in their files."""
    out, file = [], None
    for f, _, name in (p.strip().partition("::") for p in spec.split(",")):
        file = f or file
        if not re.search(rf"^def {re.escape(name)}\(", (ROOT / file).read_text(), re.M):
            out.append(f"{file}::{name}")
    return out


CACHE: Path = Path()
ENV: dict = {}

if __name__ == "__main__":
    sys.exit(main())
