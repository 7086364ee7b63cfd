"""Frames with a moved camera against the same frame again (issue 14): lavapipe (Mesa 22.3) compiles
a pass again when a uniform it inlines changes (docs/raycast-profile.md, "Where the rest of the frame
goes"); a pass that does shows moved frames several times slower than repeated ones.  The shadowed
raster passes read their lights from storage for this reason; the ray tracer's pass still reads
uniform lights.

    python benchmarks/moved_frames.py [--scene assets/scenes/whitted.toml] [--size 128] [--frames 4]
"""

import argparse
import dataclasses
import random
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
        t = time.perf_counter()
        r.render(s)
        return 1e3 * (time.perf_counter() - t)

    same = [timed(scene) for _ in range(a.frames)]
    moved = []
    rng = random.Random()                 # unseeded: positions no earlier run has seen (Mesa's disk
    for i in range(a.frames):             # shader cache would serve a repeated run's compiles)
        eye = list(scene.camera.eye)
        eye[0] += 1e-4 * rng.random()     # a new camera position each frame, the same image to the eye
        moved.append(timed(dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=tuple(eye)))))
    print(f"{a.scene} at {a.size}^2, ms a frame: the same frame again {[round(x) for x in same]}, "
          f"the camera moved each frame {[round(x) for x in moved]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
