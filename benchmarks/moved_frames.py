"""Frames with a moved camera or light against the same frame again (issue 14): lavapipe (Mesa 22.3)
compiles a pass again when a uniform value it inlines changes (docs/raycast-profile.md, "The ray
tracer's pass"); a pass that does shows moved frames several times slower than repeated ones.  The
shadowed raster passes and the ray tracer's pass read their lights (and the ray tracer its
parameters) from storage for this reason.  Wall and CPU ms a frame (process time: lavapipe's
threads included), repeated, camera moved, first light moved, interleaved frame by frame.

    python benchmarks/moved_frames.py [--scene assets/scenes/whitted.toml] [--size 128] [--frames 4]
"""

import argparse
import dataclasses
import random
import statistics
import time

import wgpu_illum as wi


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="assets/scenes/whitted.toml")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--frames", type=int, default=4)
    a = ap.parse_args(argv)
    scene = wi.load_scene(a.scene).with_overrides(width=a.size, height=a.size)
    r = wi.Renderer()
    r.render(scene)
    r.render(scene)

    def timed(s):
        t, c = time.perf_counter(), time.process_time()
        r.render(s)
        return 1e3 * (time.perf_counter() - t), 1e3 * (time.process_time() - c)

    rng = random.Random()                 # unseeded: positions no earlier run has seen (Mesa's disk
                                          # shader cache would serve a repeated run's compiles)
    def camera_moved():
        eye = list(scene.camera.eye)
        eye[0] += 1e-4 * rng.random()     # a new camera position each frame, the same image to the eye
        return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=tuple(eye)))

    def light_moved():
        lights = list(scene.lights)
        if not lights:
            return scene
        field = "position" if getattr(lights[0], "position", None) is not None else "direction"
        v = list(getattr(lights[0], field))
        v[0] += 1e-4 * rng.random()
        lights[0] = dataclasses.replace(lights[0], **{field: tuple(v)})
        return dataclasses.replace(scene, lights=lights)

    rows = {"the same frame again": [], "the camera moved": [], "the first light moved": []}
    for _ in range(a.frames):
        rows["the same frame again"].append(timed(scene))
        rows["the camera moved"].append(timed(camera_moved()))
        rows["the first light moved"].append(timed(light_moved()))
    parts = [f"{k} {[round(w) for w, _ in v]} (median {statistics.median(w for w, _ in v):.0f}, "
             f"CPU {statistics.median(c for _, c in v):.0f})" for k, v in rows.items()]
    print(f"{a.scene} at {a.size}^2, ms a frame: " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
