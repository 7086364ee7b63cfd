"""An independent implementation to check against: Mesa's OpenGL 1.x fixed-function lighting.

A :class:`~wgpu_illum.scene.model.Scene` restricted to what GL 1.x can express (at most GL_MAX_LIGHTS = 8
lights, one material per object, ``shading = "gouraud"``, ``specular_model = "blinn"``,
``n_s`` <= 128, spot exponents <= 128) is rendered by Mesa's fixed-function pipeline on llvmpipe
(PyOpenGL through OSMesa, a float32 RGBA colour buffer), configured as the README's "OpenGL 1.x
fixed-function lighting" table says:

==================================  ===============================================================
GL                                   from
==================================  ===============================================================
GL_PROJECTION                        built here from ``scene.camera`` (gluPerspective / glOrtho
                                     equivalent, GL's z range [-1, 1]); x and y rows equal
                                     ``plan.projection``'s (WebGPU's z range [0, 1])
glLightfv(GL_POSITION, ...)          ``plan.lights`` (eye space) with an identity modelview, so GL
                                     stores exactly the positions and directions our GPU reads;
                                     directional lights as (L, 0) with L towards the light
GL_SPOT_DIRECTION / CUTOFF / EXP     the record's eye-space axis, the scene's cutoff and exponent
GL_CONSTANT/LINEAR/QUADRATIC_ATT.    the record's attenuation
light GL_AMBIENT/DIFFUSE/SPECULAR    the record's ambient, diffuse, specular
glMaterialfv (front and back)        the object's material record (k_a, k_d, k_s, emission, n_s)
GL_LIGHT_MODEL_AMBIENT               ``scene.ambient``
GL_LIGHT_MODEL_LOCAL_VIEWER          ``scene.viewer == "local"``
GL_LIGHT_MODEL_TWO_SIDE              false (one-sided, as ours); GL_SINGLE_COLOR (no separate
                                     specular)
GL_NORMALIZE                         on (ours normalises every normal: ``safe_normalize``)
GL_MODELVIEW per object              ``plan.objects[i].model_view`` (glLoadMatrixd; Mesa rounds it
                                     to float32, exactly as ``ObjectPlan.mv32``)
vertex/normal arrays                 ``plan.objects[i].mesh`` (float32 positions and normals)
==================================  ===============================================================

Two things come back (:func:`gl_render`):

- per vertex: every vertex drawn once as GL_POINTS in GL_FEEDBACK mode (GL_3D_COLOR_TEXTURE), which
  returns Mesa's lit (and, as GL 1.x says, clamped) colour of each vertex that survives clipping;
  the vertex index rides along as its texture coordinate, so clipped vertices are just missing
  (NaN), never mis-ordered;
- per pixel: the triangles drawn GL_SMOOTH, depth-tested, into the float32 colour buffer,
  glReadPixels(GL_FLOAT), rows flipped so that row 0 is the top.

What Mesa 22.3 on llvmpipe computes (gallium drivers do not use the old swtnl module - no
SpotExpTable, no shininess table, no "skip lights with attenuation < 1e-3"): the fixed-function
state is compiled into a vertex program (src/mesa/main/ffvertex_prog.c), executed by llvmpipe's
JIT in float32::

    VP = normalize(P_l - V) (rsq),  d = rcp(rsq(|P_l - V|^2))
    f_rad = rcp(a0 + a1 d + a2 d^2)              only if (a0, a1, a2) != (1, 0, 0); no 1e-6 floor
    spot = dot(-VP, normalize(S)); f_ang = (cos_cutoff < spot) ? pow(spot, exponent) : 0
    H = normalize(VP - normalize(V)) (local viewer) | normalize(VP + (0, 0, 1)) (infinite)
    LIT: diffuse max(N.VP, 0); specular (N.VP <= 0) ? 0 : pow(max(N.H, 0), clamp(n_s, -128, 128))
         with shininess 0 exactly no half vector is formed and N.VP fills the LIT operand: the
         specular factor is 1 for N.VP > 0 for unattenuated lights ("degenerate LIT", as GL's
         (N.H)^0 = 1) but pow(N.VP, N.VP) for attenuated ones (see shininess_zero_colors)
    colour = emission + k_a I_a + sum f_rad f_ang (k_a I_amb + k_d I_diff max(N.VP, 0) + k_s I_spec s)
    clamped to [0, 1] (GL_CLAMP_VERTEX_COLOR, default GL_TRUE)

pow is llvmpipe's exp2(y log2 x) - the same primitive lavapipe uses for WGSL's pow - so the error
bound of the WGSL model (``reference/bounds.py``) also bounds Mesa's result; the known
differences from the wgpu-illum model are listed in :data:`KNOWN_DIFFERENCES` and measured by
``tests/conform/test_gl_fixed_function.py``.

Requires PyOpenGL and libOSMesa (Debian: ``apt-get install libosmesa6``); ``PYOPENGL_PLATFORM``
must be ``osmesa`` (set here when unset) before OpenGL is first imported.
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.core import enums
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import FramePlan, make_plan
from wgpu_illum.scene.model import Scene, SpotLight

GL_MAX_SHININESS = 128.0
GL_MAX_SPOT_EXPONENT = 128.0

KNOWN_DIFFERENCES = {
    "clamp": "GL clamps every lit vertex colour to [0, 1]; wgpu-illum keeps the linear value "
             "(compare with clamp(ours, 0, 1): clamping is 1-Lipschitz, so no bound grows)",
    "shininess_zero": "n_s = 0: wgpu-illum gives k_s I_spec only where N.H > 0 (x^0 = 0 for x <= 0); GL's "
                      "equation gives it wherever N.L > 0; Mesa 22.3 does that for unattenuated lights but "
                      "gives k_s I_spec (N.L)^(N.L) for attenuated ones (a Mesa bug; up to 0.21 here)",
    "clamp_before_interpolation": "GL clamps per vertex, then interpolates: where a triangle has vertex "
                                  "values above 1, GL's pixels are not clamp(our pixels)",
    "attenuation_floor": "wgpu-illum floors a0 + a1 d + a2 d^2 at 1e-6; GL divides by it "
                         "(differs only where the denominator is < 1e-6, i.e. f_rad > 1e6)",
    "cone_rim": "inside the cone: GL cos_cutoff < cos_alpha (strict), wgpu-illum cos_alpha >= cos_cutoff; "
                "GL's cos_cutoff is cosf(float), ours cos in float64 rounded once",
    "light_at_vertex": "d = 0: wgpu-illum takes L = 0 (per-light ambient only); Mesa agrees for an "
                       "unattenuated light but gives NaN for an attenuated one (1.0 once clamped)",
    "ranges": "GL accepts n_s and spot exponent in [0, 128] only; wgpu-illum up to 10000 / 1000",
    "per_vertex_only": "GL lights per vertex only: compare Gouraud",
}


class GLUnavailable(RuntimeError):
    """PyOpenGL or OSMesa cannot run here (the message says what to install)."""


class GLIncompatible(ValueError):
    """The scene uses something GL 1.x fixed-function lighting cannot express."""


# ------------------------------------------------------------------------------------------------
# Loading PyOpenGL + OSMesa
# ------------------------------------------------------------------------------------------------

_GL = None
_REASON: str | None = None


def _load():
    """(GL, osmesa) or raise GLUnavailable; cached."""
    global _GL, _REASON
    if _GL is not None:
        return _GL
    if _REASON is not None:
        raise GLUnavailable(_REASON)
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        if os.environ["PYOPENGL_PLATFORM"] != "osmesa":
            raise GLUnavailable(f"PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']!r}: the GL reference "
                                "needs 'osmesa' (set before OpenGL is first imported)")
        try:
            from OpenGL import GL, osmesa
        except ImportError as e:
            raise GLUnavailable(f"PyOpenGL not installed ({e}); pip install 'PyOpenGL>=3.1.7'") from e
        except Exception as e:  # noqa: BLE001 - PyOpenGL raises assorted errors without libOSMesa
            first = str(e).splitlines()[0] if str(e) else ""
            raise GLUnavailable(f"libOSMesa not loadable ({type(e).__name__}: {first}); "
                                "apt-get install libosmesa6") from e
    except GLUnavailable as e:
        _REASON = str(e)
        raise
    _GL = (GL, osmesa)
    return _GL


def osmesa_context(osmesa, unavailable: type = GLUnavailable):
    """A new OSMesa context (RGBA, 24-bit depth buffer), for GLContext here and peers.MesaGLPeer;
    raises ``unavailable``, with the install hint, where none can be made."""
    try:
        ctx = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    except Exception as e:  # noqa: BLE001
        raise unavailable(f"OSMesaCreateContextExt failed ({e}); apt-get install libosmesa6") from e
    if not ctx:
        raise unavailable("OSMesaCreateContextExt returned NULL")
    return ctx


class GLContext:
    """One OSMesa context (RGBA, 24-bit depth) rendering into a float32 client buffer; the buffer is
    replaced when the size changes.  Use :meth:`get` (one per process)."""

    _instance: "GLContext | None" = None

    def __init__(self):
        GL, osmesa = _load()
        self.GL, self.osmesa = GL, osmesa
        self.ctx = osmesa_context(osmesa)
        self.size = None
        self._buf = None
        self.make_current(4, 4)
        self.renderer = GL.glGetString(GL.GL_RENDERER).decode()
        self.version = GL.glGetString(GL.GL_VERSION).decode()
        self.max_lights = int(GL.glGetIntegerv(GL.GL_MAX_LIGHTS))
        bits = int(GL.glGetIntegerv(GL.GL_RED_BITS))
        if bits != 32:
            raise GLUnavailable(f"OSMesa gave a {bits}-bit colour buffer for GL_FLOAT (want 32)")
        ext = GL.glGetString(GL.GL_EXTENSIONS) or b""
        self.has_clamp_control = b"GL_ARB_color_buffer_float" in ext

    @classmethod
    def get(cls) -> "GLContext":
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance

    def make_current(self, w: int, h: int):
        if self.size != (w, h):
            self._buf = (ctypes.c_float * (w * h * 4))()
            if not self.osmesa.OSMesaMakeCurrent(self.ctx, self._buf, self.GL.GL_FLOAT, w, h):
                raise GLUnavailable(f"OSMesaMakeCurrent(GL_FLOAT, {w}x{h}) failed")
            self.size = (w, h)
        else:
            self.osmesa.OSMesaMakeCurrent(self.ctx, self._buf, self.GL.GL_FLOAT, w, h)


# ------------------------------------------------------------------------------------------------
# Scene -> GL state
# ------------------------------------------------------------------------------------------------

def gl_projection(scene: Scene, width: int, height: int) -> np.ndarray:
    """GL's projection (z_ndc in [-1, 1]) from ``scene.camera``: gluPerspective's matrix (perspective)
    or glOrtho's (orthographic).  (4, 4) float64, column vector convention."""
    c = scene.camera
    aspect = width / height
    n, f = float(c.near), float(c.far)
    m = np.zeros((4, 4))
    if c.type == "orthographic":
        m[0, 0] = 2.0 / (float(c.height) * aspect)
        m[1, 1] = 2.0 / float(c.height)
        m[2, 2] = -2.0 / (f - n)
        m[2, 3] = -(f + n) / (f - n)
        m[3, 3] = 1.0
    else:
        cot = 1.0 / math.tan(math.radians(float(c.fov_y)) / 2.0)
        m[0, 0] = cot / aspect
        m[1, 1] = cot
        m[2, 2] = (f + n) / (n - f)
        m[2, 3] = 2.0 * f * n / (n - f)
        m[3, 2] = -1.0
    return m


def check_gl_compatible(scene: Scene, plan: FramePlan, max_lights: int = 8) -> None:
    """Raise GLIncompatible naming the first thing GL 1.x fixed function cannot express."""
    if len(scene.lights) > max_lights:
        raise GLIncompatible(f"{len(scene.lights)} lights > GL_MAX_LIGHTS = {max_lights}")
    for i, light in enumerate(scene.lights):
        if isinstance(light, SpotLight) and float(light.exponent) > GL_MAX_SPOT_EXPONENT:
            raise GLIncompatible(f"lights[{i}].exponent = {light.exponent} > 128 (GL_SPOT_EXPONENT range)")
    for obj in plan.objects:
        m = obj.record["material"]
        if obj.shading != "gouraud":
            raise GLIncompatible(f"{obj.name}: shading {obj.shading!r}; GL lights per vertex (use 'gouraud')")
        if obj.specular_model != "blinn":
            raise GLIncompatible(f"{obj.name}: specular_model {obj.specular_model!r}; GL is Blinn-Phong")
        if float(m["n_s"]) > GL_MAX_SHININESS:
            raise GLIncompatible(f"{obj.name}: n_s = {float(m['n_s'])} > 128 (GL_SHININESS range)")


def _v4(v, w=1.0):
    return (*(float(x) for x in np.asarray(v, np.float32)[:3]), float(w))


def _setup_lights(GL, scene: Scene, plan: FramePlan):
    """Frame state: lights in eye space (identity modelview while glLightfv), light model."""
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadIdentity()
    GL.glEnable(GL.GL_LIGHTING)
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, _v4(plan.frame["ambient"]))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER,
                     GL.GL_TRUE if int(plan.frame["viewer"]) == enums.VIEWER_LOCAL else GL.GL_FALSE)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, GL.GL_FALSE)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, GL.GL_SINGLE_COLOR)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    GL.glEnable(GL.GL_NORMALIZE)
    for i in range(8):
        GL.glDisable(GL.GL_LIGHT0 + i)
    for i, (light, rec) in enumerate(zip(scene.lights, plan.lights)):
        L = GL.GL_LIGHT0 + i
        GL.glEnable(L)
        GL.glLightfv(L, GL.GL_AMBIENT, _v4(rec["ambient"]))
        GL.glLightfv(L, GL.GL_DIFFUSE, _v4(rec["diffuse"]))
        GL.glLightfv(L, GL.GL_SPECULAR, _v4(rec["specular"]))
        a0, a1, a2 = (float(x) for x in rec["attenuation"])
        GL.glLightf(L, GL.GL_CONSTANT_ATTENUATION, a0)
        GL.glLightf(L, GL.GL_LINEAR_ATTENUATION, a1)
        GL.glLightf(L, GL.GL_QUADRATIC_ATTENUATION, a2)
        kind = int(rec["kind"])
        if kind == enums.LIGHT_DIRECTIONAL:
            GL.glLightfv(L, GL.GL_POSITION, _v4(rec["direction"], 0.0))   # towards the light, w = 0
        else:
            GL.glLightfv(L, GL.GL_POSITION, _v4(rec["position"], 1.0))
        if kind == enums.LIGHT_SPOT:
            GL.glLightfv(L, GL.GL_SPOT_DIRECTION, _v4(rec["direction"])[:3])
            GL.glLightf(L, GL.GL_SPOT_CUTOFF, float(light.cutoff))
            GL.glLightf(L, GL.GL_SPOT_EXPONENT, float(light.exponent))
        else:
            GL.glLightf(L, GL.GL_SPOT_CUTOFF, 180.0)
            GL.glLightf(L, GL.GL_SPOT_EXPONENT, 0.0)


def _set_material(GL, m):
    face = GL.GL_FRONT_AND_BACK
    GL.glMaterialfv(face, GL.GL_AMBIENT, _v4(m["k_a"]))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, _v4(m["k_d"]))
    GL.glMaterialfv(face, GL.GL_SPECULAR, _v4(m["k_s"]))
    GL.glMaterialfv(face, GL.GL_EMISSION, _v4(m["emission"]))
    GL.glMaterialf(face, GL.GL_SHININESS, float(m["n_s"]))


@dataclass
class GLResult:
    vertex_colors: list            # per object: (n_vertices, 4) float32 (NaN where clipped)
    image: np.ndarray | None       # (H, W, 4) float32, row 0 at the top (None if not drawn)
    plan: FramePlan
    projection: np.ndarray         # the GL projection used (float64)
    info: dict = field(default_factory=dict)


def _feedback_colors(GL, n: int) -> np.ndarray:
    """Mesa's lit colour of each of ``n`` vertices, from GL_FEEDBACK of GL_POINTS (GL_3D_COLOR_TEXTURE:
    token, x, y, z, r, g, b, a, s, t, r, q per point; s carries the vertex index)."""
    from OpenGL.raw.GL.VERSION.GL_1_0 import glFeedbackBuffer, glRenderMode
    per = 1 + 3 + 4 + 4
    size = per * n + 16
    fb = (ctypes.c_float * size)()
    index = np.zeros((n, 2), np.float32)
    index[:, 0] = np.arange(n, dtype=np.float32)
    GL.glEnableClientState(GL.GL_TEXTURE_COORD_ARRAY)
    GL.glTexCoordPointer(2, GL.GL_FLOAT, 0, index)
    glFeedbackBuffer(size, GL.GL_3D_COLOR_TEXTURE, fb)
    glRenderMode(GL.GL_FEEDBACK)
    GL.glDrawArrays(GL.GL_POINTS, 0, n)
    count = glRenderMode(GL.GL_RENDER)
    GL.glDisableClientState(GL.GL_TEXTURE_COORD_ARRAY)
    if count < 0:
        raise RuntimeError("GL feedback buffer overflow")
    data = np.frombuffer(fb, dtype=np.float32, count=count).copy()
    if count % per:
        raise RuntimeError(f"unexpected feedback stream ({count} values, not a multiple of {per})")
    rec = data.reshape(-1, per)
    if not np.all(rec[:, 0] == float(GL.GL_POINT_TOKEN)):
        raise RuntimeError("unexpected tokens in the feedback stream")
    out = np.full((n, 4), np.nan, np.float32)
    idx = rec[:, 8].astype(np.int64)
    out[idx] = rec[:, 4:8]
    return out


def gl_render(scene: Scene, *, plan: FramePlan | None = None, image: bool = True, per_vertex: bool = True,
              clamp: bool = True) -> GLResult:
    """Render ``scene`` with Mesa's fixed-function GL (see the module docstring).

    ``plan``: the wgpu-illum FramePlan to take meshes, matrices, lights and materials from (made
    here when None).  ``clamp=False`` turns GL_CLAMP_VERTEX_COLOR off (ARB_color_buffer_float) to
    see Mesa's unclamped lighting; GL 1.x itself always clamps."""
    ctx = GLContext.get()
    GL = ctx.GL
    if plan is None:
        plan = make_plan(scene, AssetCache())
    check_gl_compatible(scene, plan, ctx.max_lights)
    w, h = plan.width, plan.height
    ctx.make_current(w, h)
    GL.glViewport(0, 0, w, h)
    GL.glDisable(GL.GL_DITHER)
    GL.glDisable(GL.GL_BLEND)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glDisable(GL.GL_TEXTURE_2D)
    GL.glShadeModel(GL.GL_SMOOTH)
    GL.glHint(GL.GL_PERSPECTIVE_CORRECTION_HINT, GL.GL_NICEST)
    if ctx.has_clamp_control:
        GL.glClampColor(GL.GL_CLAMP_VERTEX_COLOR, GL.GL_TRUE if clamp else GL.GL_FALSE)
        GL.glClampColor(GL.GL_CLAMP_FRAGMENT_COLOR, GL.GL_TRUE if clamp else GL.GL_FALSE)
        GL.glClampColor(GL.GL_CLAMP_READ_COLOR, GL.GL_FALSE)
    elif not clamp:
        raise GLUnavailable("no GL_ARB_color_buffer_float: cannot turn colour clamping off")
    proj = gl_projection(scene, w, h)
    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadMatrixd(np.ascontiguousarray(proj.T))
    _setup_lights(GL, scene, plan)
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    arrays = []
    for obj in plan.objects:
        arrays.append((np.ascontiguousarray(obj.mesh.positions, np.float32),
                       np.ascontiguousarray(obj.mesh.normals, np.float32),
                       np.ascontiguousarray(obj.mesh.faces, np.uint32)))
    vcols = []
    if per_vertex:
        for obj, (pos, nrm, _) in zip(plan.objects, arrays):
            GL.glMatrixMode(GL.GL_MODELVIEW)
            GL.glLoadMatrixd(np.ascontiguousarray(obj.model_view.T))
            _set_material(GL, obj.record["material"])
            GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
            GL.glNormalPointer(GL.GL_FLOAT, 0, nrm)
            vcols.append(_feedback_colors(GL, pos.shape[0]))
    img = None
    if image:
        bg = plan.background
        GL.glClearColor(*(float(x) for x in bg))
        GL.glClearDepth(1.0)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        for obj, (pos, nrm, idx) in zip(plan.objects, arrays):
            GL.glMatrixMode(GL.GL_MODELVIEW)
            GL.glLoadMatrixd(np.ascontiguousarray(obj.model_view.T))
            _set_material(GL, obj.record["material"])
            GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
            GL.glNormalPointer(GL.GL_FLOAT, 0, nrm)
            GL.glDrawElements(GL.GL_TRIANGLES, idx.size, GL.GL_UNSIGNED_INT, idx)
        GL.glFinish()
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        out = np.empty((h, w, 4), np.float32)
        GL.glReadPixels(0, 0, w, h, GL.GL_RGBA, GL.GL_FLOAT, out)
        img = np.ascontiguousarray(out[::-1])
    GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
    GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
    err = GL.glGetError()
    if err:
        raise RuntimeError(f"GL error 0x{err:x} while rendering the GL reference")
    return GLResult(vcols, img, plan, proj, {"renderer": ctx.renderer, "version": ctx.version, "clamp": clamp})


# ------------------------------------------------------------------------------------------------
# wgpu-illum's side: per-vertex colours, float64 and GPU
# ------------------------------------------------------------------------------------------------

def gpu_vertex_colors(renderer, scene: Scene):
    """Per object: the GPU's own per-vertex Gouraud intensities (n, 4) float32, from the renderer's
    ``cs_shade_vertices`` pass (``render_frame(vertex_colors=True)``).  Objects that are not Gouraud
    get None.  Returns (plan, colours)."""
    res = renderer.render_frame(scene, vertex_colors=True)
    return res.plan, [c if o.shading == "gouraud" else None for o, c in zip(res.plan.objects, res.vertex_colors)]


# ------------------------------------------------------------------------------------------------
# Tolerances: the WGSL-rule bound of the model plus what Mesa does differently in float32
# ------------------------------------------------------------------------------------------------

# Mesa inverts the float32 modelview itself (src/mesa/math/m_matrix.c, cofactors / determinant in
# float32) where wgpu-illum inverts the float64 one and rounds once: an error in the normal's
# direction of about (cofactor 3 + determinant 3 + scale 2) eps times the condition number.
NORMAL_MATRIX_EPS = 8
# Mesa renormalises the (float32, unit) spot axis in float32 (dot 3, rsq 2, product 1: <= 3 eps in
# direction) and takes cos_cutoff = cosf(float cutoff) (<= 1 eps from our cos rounded once):
# cos_alpha and the cone test move by <= 4 eps.
SPOT_COS_EPS = 4
REL_FLOOR = 1e-3     # relative differences are taken against max(|reference|, REL_FLOOR)


def _cond(m3: np.ndarray) -> float:
    s = np.linalg.svd(m3, compute_uv=False)
    return float(s[0] / s[-1])


def vertex_bounds(plan: FramePlan, obj, exact: bool = False) -> dict:
    """Float64 reference colours at the eye-space vertices of ``obj`` and the bound a float32
    evaluation (ours on the GPU: ``bound``; Mesa's: ``bound_gl``) stays within.

    ``bound`` is ``reference.bounds.shade_bounds`` (WGSL's accuracy rules, with the float32 vertex
    transform's error).  Mesa evaluates the same formula with the same primitives on llvmpipe
    (mul/add/fma, rsq, rcp, pow = exp2(y log2 x)), so the same rules bound it, plus
    ``bound_gl - bound``: its own normal matrix (NORMAL_MATRIX_EPS eps cond(MV), through the bound's
    normal-error input) and its renormalised spot axis (SPOT_COS_EPS eps on cos_alpha: relative
    a SPOT_COS_EPS eps / cos_alpha on that spot's terms, and both sides of the cone edge within that
    band)."""
    from wgpu_illum.reference import bounds as B
    from wgpu_illum.reference import lighting as ref
    from wgpu_illum.reference.image import vertex_stage
    P, N, dP, dN = vertex_stage(obj, exact)
    material = obj.record["material"]
    frame, lights = plan.frame, plan.lights
    g = ref.make_geometry(frame["viewer"], P, N)
    color = ref.reflected_sum(ref.shade(g, material, frame, lights))
    nn = np.maximum(np.linalg.norm(N, axis=-1), 1e-300)
    b = B.shade_bounds(P, N, material, frame, lights, dP, dN / nn)
    dn_gl = dN / nn + NORMAL_MATRIX_EPS * B.EPS * _cond(obj.mv32[:3, :3])
    b_gl = B.shade_bounds(P, N, material, frame, lights, dP, dn_gl)
    extra = np.zeros_like(color)
    rim = np.zeros(P.shape[0], bool)
    for light in np.asarray(lights)[: int(frame["num_lights"])]:
        if int(light["kind"]) != enums.LIGHT_SPOT:
            continue
        open_cone = light.copy()
        open_cone["cos_cutoff"] = -2.0                 # the value inside the cone, everywhere
        inc = ref.get_incident_light(open_cone, P)
        inside = ref.reflected_sum(ref.re_direct(inc, g, material))
        cos_a = np.sum(-inc.direction * ref._f(light["direction"]), -1)
        d = np.maximum(np.linalg.norm(ref._f(light["position"]) - P, axis=-1), 1e-300)
        dcos = SPOT_COS_EPS * B.EPS
        a = float(light["spot_exponent"])
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(cos_a > 0, a * dcos / np.maximum(cos_a, 1e-300), np.inf if a > 0 else 0.0)
        band = np.abs(cos_a - float(light["cos_cutoff"])) <= dcos + 32 * B.EPS + 2 * dP / d
        ins = cos_a >= float(light["cos_cutoff"])
        extra += np.where(ins[:, None], np.nan_to_num(inside * rel[:, None], nan=0.0, posinf=np.inf), 0.0)
        extra += np.where(band[:, None], inside * (1 + 1e-6), 0.0)
        rim |= band
    return {"P": P, "N": N, "color": color, "bound": b["total"], "bound_gl": b_gl["total"] + extra,
            "ambiguous": b["ambiguous"] | rim}


def pixel_reference(plan: FramePlan, visibility: np.ndarray, vb: list, clamp: bool = True):
    """What Mesa's GL_SMOOTH image should be at our visibility buffer's coverage: the float64 vertex
    colours, clamped first when GL clamps (GL clamps per vertex, before interpolation), interpolated
    with the GPU's perspective-correct barycentrics.  Returns (color (H, W, 3), bound_gl (H, W, 3),
    covered): bound_gl = interpolated vertex bound_gl + the float32 interpolation allowance of
    ``reference.image`` (llvmpipe interpolates both images)."""
    from wgpu_illum.reference.image import barycentric_gradients, interpolate, interpolation_allowance
    h, w = visibility.shape[:2]
    color = np.broadcast_to(np.asarray(plan.background[:3], np.float64), (h, w, 3)).copy()
    bound = np.zeros((h, w, 3))
    covered = visibility[..., 0] > 0
    b12_all = visibility[..., 2:4].copy().view(np.float32).astype(np.float64)
    for obj, v in zip(plan.objects, vb):
        sel = visibility[..., 0] == obj.index + 1
        if not sel.any():
            continue
        fid = visibility[..., 1][sel].astype(np.int64)
        b12 = b12_all[sel]
        bary = np.concatenate([1.0 - b12.sum(-1, keepdims=True), b12], axis=-1)
        faces = obj.mesh.faces.astype(np.int64)
        ys, xs = np.nonzero(sel)
        grads = barycentric_gradients(plan, obj, fid, bary, v["P"])
        cv = np.clip(v["color"], 0.0, 1.0) if clamp else v["color"]
        c, _ = interpolate(cv, faces, fid, bary)
        bi, _ = interpolate(v["bound_gl"], faces, fid, bary)
        color[sel] = c
        bound[sel] = bi + interpolation_allowance(cv, faces, fid, grads, xs + 0.5, ys + 0.5)[:, None]
    return color, bound, covered


def _stats(err, ref, bound, mask=None) -> dict:
    if mask is not None:
        err, ref, bound = err[mask], ref[mask], bound[mask]
    if err.size == 0:
        return {"n": 0, "max_abs": 0.0, "max_rel": 0.0, "err_over_bound": 0.0}
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(bound > 0, err / bound, np.where(err > 0, np.inf, 0.0))
    return {"n": int(err.shape[0]), "max_abs": float(err.max()),
            "max_rel": float((err / np.maximum(np.abs(ref), REL_FLOOR)).max()),
            "err_over_bound": float(ratio.max())}


def compare(scene: Scene, renderer, *, clamp: bool = True) -> dict:
    """Mesa's fixed-function GL against wgpu-illum on ``scene`` (GL-compatible, Gouraud).

    Per vertex (vertices that survive GL's clipping): Mesa's feedback colours against the float64
    reference (clamped when GL clamps) and against the GPU's own cs_shade_vertices colours; per
    pixel (covered pixels off face and object edges, ``reference.image.edge_mask``): Mesa's float32
    image against the reference at our visibility buffer and against our Gouraud image.  Each entry
    has n, max_abs, max_rel (against max(|ref|, REL_FLOOR)) and err_over_bound, the bound being
    the one a float32 evaluation must meet (see :func:`vertex_bounds`, :func:`pixel_reference`;
    GL against GPU: the sum of both sides' bounds)."""
    from wgpu_illum.reference.image import edge_mask, reshade
    plan, gpu_v = gpu_vertex_colors(renderer, scene)
    res = renderer.render_frame(scene, visibility=True)
    gl = gl_render(scene, plan=plan, clamp=clamp)
    cl = (lambda x: np.clip(x, 0.0, 1.0)) if clamp else (lambda x: x)
    vb = [vertex_bounds(plan, obj) for obj in plan.objects]
    out = {"renderer": gl.info["renderer"], "version": gl.info["version"], "clamp": clamp, "objects": []}
    e_ref, e_gpu, r_all, b_ref, b_gpu, amb_all, over1 = [], [], [], [], [], [], 0
    for obj, v, gv, glv in zip(plan.objects, vb, gpu_v, gl.vertex_colors):
        ok = ~np.isnan(glv[:, 0])
        glc = glv[ok, :3].astype(np.float64)
        ref = cl(v["color"][ok])
        gpu = cl(gv[ok, :3].astype(np.float64))
        e_ref.append(np.abs(glc - ref))
        e_gpu.append(np.abs(glc - gpu))
        r_all.append(ref)
        b_ref.append(v["bound_gl"][ok])
        b_gpu.append(v["bound_gl"][ok] + v["bound"][ok])
        amb_all.append(v["ambiguous"][ok])
        over1 += int((v["color"][ok] > 1).any(-1).sum())
        out["objects"].append({"name": obj.name, "vertices": int(ok.size), "compared": int(ok.sum())})
    cat = np.concatenate
    e_ref, e_gpu, r_all, b_ref, b_gpu, amb = cat(e_ref), cat(e_gpu), cat(r_all), cat(b_ref), cat(b_gpu), cat(amb_all)
    out["vertex"] = {"gl_vs_ref": _stats(e_ref, r_all, b_ref), "gl_vs_gpu": _stats(e_gpu, r_all, b_gpu),
                     "gl_vs_ref_unambiguous": _stats(e_ref, r_all, b_ref, ~amb),
                     "ambiguous": int(amb.sum()), "ref_over_1": over1}
    vis = res.visibility
    pref, pbound, covered = pixel_reference(plan, vis, vb, clamp=clamp)
    ours_ref, ours_bound, _ = reshade(plan, vis)
    interior = covered & ~edge_mask(vis)
    glp = gl.image[..., :3].astype(np.float64)
    ours = cl(res.color[..., :3].astype(np.float64))
    out["pixel"] = {"gl_vs_ref": _stats(np.abs(glp - pref), pref, pbound, interior),
                    "gl_vs_gpu": _stats(np.abs(glp - ours), pref, pbound + ours_bound, interior),
                    "covered": int(covered.sum()), "interior": int(interior.sum()),
                    "edge_max_abs": float(np.abs(glp - ours)[covered & ~interior].max(initial=0.0))}
    out["_arrays"] = {"plan": plan, "gl": gl, "gpu_vertex": gpu_v, "vertex_bounds": vb, "result": res,
                      "pixel_ref": pref, "pixel_bound": pbound, "interior": interior}
    return out


# ------------------------------------------------------------------------------------------------
# n_s = 0: what GL specifies and what Mesa computes
# ------------------------------------------------------------------------------------------------

def shininess_zero_colors(plan: FramePlan, obj, variant: str = "mesa"):
    """Per-vertex colours for a material with n_s = 0, under two readings (float64), with an error
    allowance for a float32 evaluation (n, 3) on top of ``vertex_bounds(...)["bound_gl"]``.

    ``"gl_spec"``: GL's equation with (N.H)^0 = 1: specular k_s I_spec wherever N.L > 0.
    ``"mesa"``: Mesa's ffvertex_prog.c: with shininess 0 it skips the half vector and writes N.L
    into all four components of the LIT operand, so for an attenuated light (a spot, or a0, a1,
    a2 != 1, 0, 0) LIT returns (N.L)^(N.L) as the specular factor; for the others a "degenerate
    LIT" returns 1 (so: as ``gl_spec``).  The allowance for (N.L)^(N.L) is its derivative times
    N.L's float32 error (32 eps: normal 10 + normal matrix 8 + light direction 11 + dot 3) plus
    pow's own error (``bounds.pow_error``)."""
    from wgpu_illum.reference import bounds as B
    from wgpu_illum.reference import lighting as ref
    from wgpu_illum.reference.image import vertex_stage
    P, N, _, _ = vertex_stage(obj)
    m = obj.record["material"]
    g = ref.make_geometry(plan.frame["viewer"], P, N)
    c = ref.ambient_emission(m, plan.frame["ambient"]) + np.zeros_like(P)
    allow = np.zeros_like(P)
    for light in np.asarray(plan.lights)[: int(plan.frame["num_lights"])]:
        inc = ref.get_incident_light(light, P)
        kind = int(light["kind"])
        attenuated = kind == enums.LIGHT_SPOT or (kind != enums.LIGHT_DIRECTIONAL and
                                                   tuple(float(a) for a in light["attenuation"]) != (1.0, 0.0, 0.0))
        ndl = np.sum(g.normal * inc.direction, -1)
        x = np.maximum(ndl, 0.0)
        att = (inc.f_rad * inc.f_ang)[:, None]
        ks_is = ref._f(m["k_s"]) * inc.specular
        if variant == "mesa" and attenuated:
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.where(ndl > 0, x ** x, 0.0)
                ds = np.where(ndl > 0, s * ((np.abs(np.log(np.maximum(x, 1e-300))) + 1) * 32 * B.EPS
                                            + B.pow_error(x, x)), 0.0)
            allow += att * ks_is * ds[:, None]
        else:
            s = np.where(ndl > 0, 1.0, 0.0)
        c += att * (ref._f(m["k_a"]) * inc.ambient + ref._f(m["k_d"]) * inc.diffuse * x[:, None]
                    + ks_is * s[:, None])
    return c, allow
