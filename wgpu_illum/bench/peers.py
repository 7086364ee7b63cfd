"""The peers the bench measures beside wgpu-illum, on the same scene (``wgpu-illum bench``).

Each peer renders a :class:`wgpu_illum.Scene` built by the bench (same meshes, same camera, same
lights as far as the peer's model allows) and exposes ``frame()``: one frame, draw + readback into
a NumPy array, which is what the bench times.  Every peer is optional (the ``bench`` extra:
``pip install -e '.[bench]'``); constructing one whose package or library is missing raises
:class:`PeerUnavailable` with a one-line reason, and the bench prints it and goes on.

- :class:`PygfxPeer`: pygfx (wgpu-based), ``MeshPhongMaterial`` with a ``PointLight`` and a
  ``SpotLight``, rendered offscreen (``rendercanvas.offscreen``).  pygfx's light model is
  physically based (three.js style: decay instead of a0 + a1 d + a2 d^2, penumbra instead of a spot
  exponent, an sRGB output pass), so its image is not our model: only its time is compared.
  ``pixel_scale=1, ppaa="none"`` renders the same number of pixels as we do; pygfx's defaults
  (``pixel_scale=2``: 2x2 SSAA, plus DDAA) are measured too, as what a user gets out of the box.
- :class:`MesaGLPeer`: Mesa's fixed-function OpenGL (glLight/glMaterial, ``GL_SMOOTH`` = Gouraud)
  on llvmpipe through PyOpenGL and OSMesa, geometry from client-side vertex arrays, glReadPixels
  into NumPy.  Configured as in the README's "OpenGL 1.x fixed-function lighting" table it is our
  Gouraud model term for term (clamped to [0, 1], 8 bits), so its error is measured too.
- :func:`numpy_reference`: the project's own float64 twin, ``reference.image.reshade`` of a frame's
  visibility buffer.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from wgpu_illum.core.camera import transform_matrix
from wgpu_illum.scene.model import (DirectionalLight, PointLight, Scene, SpotLight)


def pygfx_fov(yfov: float, aspect: float) -> float:
    """pygfx's ``fov`` (degrees) for a vertical field of view ``yfov`` (radians): pygfx's fov spans
    the mean of the width and height (height = 2 size / (1 + aspect) in its projection), so
    tan(fov / 2) = tan(yfov / 2) (1 + aspect) / 2.  Shared by this module's :class:`PygfxPeer` and
    bench/gltf_peer.py."""
    return math.degrees(2 * math.atan(math.tan(yfov / 2) * (1 + aspect) / 2))


class PeerUnavailable(Exception):
    """A peer cannot run here (package or library missing); the message says which."""


def _meshes(scene: Scene):
    """(object, material, MeshData, model matrix) per object, through the renderer's own mesh code."""
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    plan = make_plan(scene, AssetCache())
    out = []
    for obj, op in zip(scene.objects, plan.objects):
        t = obj.transform
        out.append((obj, scene.materials[obj.material], op.mesh, transform_matrix(t)))
    return plan, out


# ------------------------------------------------------------------------------------------------
# pygfx
# ------------------------------------------------------------------------------------------------

class PygfxPeer:
    """pygfx offscreen, MeshPhongMaterial, the scene's point and spot lights."""

    def __init__(self, scene: Scene, pixel_scale: float = 1.0, ppaa: str = "none"):
        os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
        try:
            import pygfx as gfx
            from rendercanvas.offscreen import RenderCanvas
        except ImportError as e:
            raise PeerUnavailable(f"pygfx not installed ({e}); pip install 'pygfx>=0.17'") from e
        self.gfx = gfx
        w, h = scene.output.width, scene.output.height
        self.canvas = RenderCanvas(size=(w, h), pixel_ratio=1)
        self.renderer = gfx.renderers.WgpuRenderer(self.canvas, pixel_scale=pixel_scale, ppaa=ppaa)
        self.name = "pygfx" if pixel_scale == 1 and ppaa == "none" else "pygfx (defaults)"
        self.settings = {"pixel_scale": pixel_scale, "ppaa": ppaa, "version": gfx.__version__}
        self.scene = gfx.Scene()
        bg = scene.output.background
        self.scene.add(gfx.Background.from_color(tuple(float(x) for x in bg)))
        _, objs = _meshes(scene)
        for obj, mat, mesh, model in objs:
            geo = gfx.Geometry(positions=np.ascontiguousarray(mesh.positions, np.float32),
                               normals=np.ascontiguousarray(mesh.normals, np.float32),
                               indices=np.ascontiguousarray(mesh.faces, np.int32))
            m = gfx.Mesh(geo, gfx.MeshPhongMaterial(
                color=tuple(float(x) for x in mat.k_d), specular=tuple(float(x) for x in mat.k_s),
                shininess=float(mat.n_s), emissive=tuple(float(x) for x in mat.emission)))
            m.local.matrix = model
            self.scene.add(m)
        self.scene.add(gfx.AmbientLight(tuple(float(x) for x in scene.ambient), 1.0))
        for light in scene.lights:
            color = tuple(float(c) for c in light.color)
            # pygfx's BRDF carries 1/pi: intensity pi * ours gives about the same brightness
            intensity = math.pi * float(light.intensity)
            if isinstance(light, SpotLight):
                gl = gfx.SpotLight(color, intensity, decay=0.0, angle=math.radians(float(light.cutoff)), penumbra=0.3)
                gl.local.position = tuple(light.position)
                gl.target.local.position = tuple(np.asarray(light.position) + np.asarray(light.direction))
                self.scene.add(gl.target)
            elif isinstance(light, PointLight):
                gl = gfx.PointLight(color, intensity, decay=0.0)
                gl.local.position = tuple(light.position)
            elif isinstance(light, DirectionalLight):
                gl = gfx.DirectionalLight(color, intensity)
                gl.local.position = tuple(-np.asarray(light.direction))
            self.scene.add(gl)
        c = scene.camera
        # pygfx's fov spans (width + height) / 2, ours the height: converted, or non-square images zoom
        self.camera = gfx.PerspectiveCamera(pygfx_fov(math.radians(float(c.fov_y)), w / h), w / h,
                                            depth_range=(float(c.near), float(c.far)))
        self.camera.local.position = tuple(c.eye)
        self.camera.look_at(tuple(c.target))
        self.canvas.request_draw(lambda: self.renderer.render(self.scene, self.camera))
        self.adapter = getattr(getattr(self.renderer.device, "adapter", None), "summary", "")

    def frame(self) -> np.ndarray:
        """Draw + readback: (H, W, 4) uint8 (sRGB-encoded, pygfx's output pass)."""
        self.canvas.request_draw()
        return np.asarray(self.canvas.draw())

    def close(self):
        try:
            self.canvas.close()
        except Exception:   # noqa: BLE001 - best effort
            pass


# ------------------------------------------------------------------------------------------------
# Mesa fixed-function OpenGL (OSMesa, llvmpipe)
# ------------------------------------------------------------------------------------------------

def _import_gl():
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        from OpenGL import GL, arrays
        if os.environ["PYOPENGL_PLATFORM"] != "osmesa":
            raise PeerUnavailable(f"PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']}: the GL peer needs osmesa")
        from OpenGL import osmesa
    except ImportError as e:
        raise PeerUnavailable(f"PyOpenGL not installed ({e}); pip install PyOpenGL") from e
    except Exception as e:   # noqa: BLE001 - PyOpenGL raises various errors when libOSMesa is missing
        if isinstance(e, PeerUnavailable):
            raise
        raise PeerUnavailable(f"OSMesa not loadable ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                              "apt-get install libosmesa6") from e
    return GL, arrays, osmesa


class MesaGLPeer:
    """Fixed-function GL 1.x lighting, GL_SMOOTH (per-vertex, Gouraud), via OSMesa on llvmpipe."""

    name = "Mesa GL"
    _current = None          # the peer whose OSMesa context is current on this thread

    def __init__(self, scene: Scene, cull_faces: bool = False):
        """cull_faces: glEnable(GL_CULL_FACE) for the objects our renderer culls (plan.cull_back),
        so that GL draws the same triangles we do; False is GL's default (and what a user of
        fixed-function GL gets without asking)."""
        GL, arrays, osmesa = _import_gl()
        self.cull_faces = cull_faces
        self.GL = GL
        w, h = scene.output.width, scene.output.height
        self.w, self.h = w, h
        from wgpu_illum.conform.glref import osmesa_context
        self.ctx = osmesa_context(osmesa, PeerUnavailable)     # its own: two peers interleave
        self._buf = arrays.GLubyteArray.zeros((h, w, 4))
        if not osmesa.OSMesaMakeCurrent(self.ctx, self._buf, GL.GL_UNSIGNED_BYTE, w, h):
            raise PeerUnavailable("OSMesaMakeCurrent failed")
        MesaGLPeer._current = self
        self.osmesa = osmesa
        self.renderer_name = GL.glGetString(GL.GL_RENDERER).decode()
        self.version = GL.glGetString(GL.GL_VERSION).decode()
        max_lights = int(GL.glGetIntegerv(GL.GL_MAX_LIGHTS))
        if len(scene.lights) > max_lights:
            raise PeerUnavailable(f"{len(scene.lights)} lights > GL_MAX_LIGHTS = {max_lights}")
        plan, objs = _meshes(scene)
        self.view = plan.view
        self.objects = []
        for (obj, mat, mesh, model), op in zip(objs, plan.objects):
            if mat.specular_model != "blinn" or mat.n_s > 128:
                raise PeerUnavailable("GL fixed-function lighting is Blinn-Phong with n_s <= 128")
            self.objects.append((mat, np.ascontiguousarray(mesh.positions, np.float32),
                                 np.ascontiguousarray(mesh.normals, np.float32),
                                 np.ascontiguousarray(mesh.faces, np.uint32), model,
                                 bool(cull_faces and op.cull_back)))
        # front to back, as our renderer draws
        self.objects.sort(key=lambda o: -(self.view @ o[4])[2, 3])
        self.scene = scene
        self._setup()

    def _setup(self):
        GL, s = self.GL, self.scene
        GL.glViewport(0, 0, self.w, self.h)
        bg = s.output.background
        GL.glClearColor(*(float(x) for x in bg))
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glShadeModel(GL.GL_SMOOTH)
        GL.glEnable(GL.GL_LIGHTING)
        GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (*map(float, s.ambient), 1.0))
        GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, GL.GL_TRUE if s.viewer == "local" else GL.GL_FALSE)
        GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, GL.GL_FALSE)
        c = s.camera
        top = c.near * math.tan(math.radians(c.fov_y) / 2)
        right = top * self.w / self.h
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadIdentity()
        GL.glFrustum(-right, right, -top, top, c.near, c.far)
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadMatrixd(np.ascontiguousarray(self.view.T))   # lights are given in world space: MV = view
        for i, light in enumerate(s.lights):
            L = GL.GL_LIGHT0 + i
            GL.glEnable(L)
            base = np.asarray(light.color, float) * float(light.intensity)
            diff = base if light.diffuse is None else np.asarray(light.diffuse, float)
            spec = base if light.specular is None else np.asarray(light.specular, float)
            GL.glLightfv(L, GL.GL_AMBIENT, (*map(float, light.ambient), 1.0))
            GL.glLightfv(L, GL.GL_DIFFUSE, (*map(float, diff), 1.0))
            GL.glLightfv(L, GL.GL_SPECULAR, (*map(float, spec), 1.0))
            if isinstance(light, DirectionalLight):
                GL.glLightfv(L, GL.GL_POSITION, (*map(float, -np.asarray(light.direction)), 0.0))
                continue
            GL.glLightfv(L, GL.GL_POSITION, (*map(float, light.position), 1.0))
            a0, a1, a2 = map(float, light.attenuation)
            GL.glLightf(L, GL.GL_CONSTANT_ATTENUATION, a0)
            GL.glLightf(L, GL.GL_LINEAR_ATTENUATION, a1)
            GL.glLightf(L, GL.GL_QUADRATIC_ATTENUATION, a2)
            if isinstance(light, SpotLight) and float(light.cutoff) < 180:
                GL.glLightfv(L, GL.GL_SPOT_DIRECTION, tuple(map(float, light.direction)))
                GL.glLightf(L, GL.GL_SPOT_CUTOFF, float(light.cutoff))
                GL.glLightf(L, GL.GL_SPOT_EXPONENT, float(light.exponent))
            else:
                GL.glLightf(L, GL.GL_SPOT_CUTOFF, 180.0)
        GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
        GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)

    def frame(self) -> np.ndarray:
        """Clear, draw every object from vertex arrays, glReadPixels: (H, W, 4) uint8, row 0 on top."""
        GL = self.GL
        if MesaGLPeer._current is not self:     # two peers (plain, culling) share the thread
            self.osmesa.OSMesaMakeCurrent(self.ctx, self._buf, GL.GL_UNSIGNED_BYTE, self.w, self.h)
            MesaGLPeer._current = self
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        for mat, pos, nrm, idx, model, cull in self.objects:
            (GL.glEnable if cull else GL.glDisable)(GL.GL_CULL_FACE)    # glCullFace(GL_BACK), CCW front: defaults
            GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_AMBIENT, (*map(float, mat.k_a), 1.0))
            GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_DIFFUSE, (*map(float, mat.k_d), 1.0))
            GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_SPECULAR, (*map(float, mat.k_s), 1.0))
            GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (*map(float, mat.emission), 1.0))
            GL.glMaterialf(GL.GL_FRONT_AND_BACK, GL.GL_SHININESS, float(mat.n_s))
            GL.glPushMatrix()
            GL.glMultMatrixd(np.ascontiguousarray(model.T))
            GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
            GL.glNormalPointer(GL.GL_FLOAT, 0, nrm)
            GL.glDrawElements(GL.GL_TRIANGLES, idx.size, GL.GL_UNSIGNED_INT, idx)
            GL.glPopMatrix()
        out = np.empty((self.h, self.w, 4), np.uint8)
        GL.glReadPixels(0, 0, self.w, self.h, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, out)
        return out[::-1]

    def close(self):
        try:
            self.osmesa.OSMesaDestroyContext(self.ctx)
        except Exception:   # noqa: BLE001
            pass


# ------------------------------------------------------------------------------------------------
# The float64 NumPy reference
# ------------------------------------------------------------------------------------------------

def numpy_reference(plan, visibility):
    """``reference.image.reshade`` of a visibility buffer: (ref, bound, covered, seconds)."""
    from wgpu_illum.reference.image import reshade
    t0 = time.perf_counter()
    ref, bound, covered = reshade(plan, visibility)
    return ref, bound, covered, time.perf_counter() - t0
