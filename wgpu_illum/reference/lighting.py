"""Float64 twin of ``wgsl/lighting.wgsl`` and ``wgsl/light_loop.wgsl``.

One NumPy function per WGSL function, with the same name, the same argument order and the same
term names; each docstring names its twin.  Everything is vectorised over leading axes: a vector
argument is ``(..., 3) float``, a scalar ``(...,) float``, and a ``light`` or ``material`` is a
NumPy structured array of the dtype ``wgpu_illum.core.layout.dtype("Light" | "Material")`` (the very
bytes the GPU reads), broadcast against the points.  Inputs are converted to float64 on entry, so
the GPU (float32) and this reference see exactly the same input values.

Decisions shared with the WGSL (and tested on both sides):
- ``specular_power(x, n)``: 0 for x <= 0 whatever n (so pow(0, 0) = 0, as lavapipe computes it),
  x**n for x > 0, with x clamped to <= 1.
- ``safe_normalize``: the zero vector for a zero or non-normalisable input; a zero normal shades
  with emission and ambient only.
- ``radial_attenuation``: the denominator is floored at ATTEN_DENOM_MIN (f_rad <= 1e6).
- ``range_window``: exactly 1 for a light without a range (range 0), so the shaders leave it out
  (no HAS_RANGE) and every image without one is what it was.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.core.constants import ATTEN_DENOM_MIN, F32_MAX_SAFE
from wgpu_illum.reference.shadows import apply_shadow


def _f(x):
    return np.asarray(x, dtype=np.float64)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


class IncidentLight(NamedTuple):
    """Twin of ``struct IncidentLight`` (wgsl/lighting.wgsl)."""
    direction: np.ndarray
    f_rad: np.ndarray
    f_ang: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    ambient: np.ndarray


class Geometry(NamedTuple):
    """Twin of ``struct Geometry``."""
    position: np.ndarray
    normal: np.ndarray
    view: np.ndarray


class ReflectedLight(NamedTuple):
    """Twin of ``struct ReflectedLight``."""
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray


def safe_normalize(v):
    """Twin of ``safe_normalize`` (wgsl/lighting.wgsl): v/|v|, or 0 for a zero or non-finite v."""
    v = _f(v)
    m = np.max(np.abs(v), axis=-1)
    ok = (m > 0) & (m <= F32_MAX_SAFE)          # NaN fails both comparisons, as in WGSL
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        u = v / np.where(ok, m, 1.0)[..., None]
        out = u / np.sqrt(_dot(u, u))[..., None]
    return np.where(ok[..., None], out, 0.0)


def radial_attenuation(attenuation, d):
    """Twin of ``radial_attenuation``: f_rad = 1/max(a0 + a1 d + a2 d^2, ATTEN_DENOM_MIN)."""
    a = _f(attenuation)
    d = _f(d)
    denom = a[..., 0] + d * (a[..., 1] + d * a[..., 2])
    return 1.0 / np.maximum(denom, ATTEN_DENOM_MIN)


def range_window(light_range, d):
    """Twin of ``range_window`` (wgsl/lighting.wgsl): glTF's window clamp(1 - (d/range)^4, 0, 1)^2,
    1 where light_range <= 0 (no range)."""
    r, d = _f(light_range), _f(d)
    has = r > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        q = d / np.where(has, r, 1.0)
        t = np.clip(1.0 - (q * q) * (q * q), 0.0, 1.0)
    return np.where(has, t * t, 1.0)


def specular_power(x, n):
    """Twin of ``specular_power``: 0 for x <= 0 (n = 0 included), min(x, 1)^n for x > 0."""
    x = _f(x)
    n = _f(n)
    pos = x > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        val = np.power(np.minimum(np.where(pos, x, 1.0), 1.0), n)
    return np.where(pos, val, 0.0)


def spot_attenuation(cos_alpha, cos_cutoff, exponent):
    """Twin of ``spot_attenuation``: 0 outside the cone, 1 inside for exponent 0, else cos_alpha^a."""
    cos_alpha = _f(cos_alpha)
    cos_cutoff = _f(cos_cutoff)
    exponent = _f(exponent)
    inside = ~(cos_alpha < cos_cutoff)
    return np.where(inside, np.where(exponent == 0, 1.0, specular_power(cos_alpha, exponent)), 0.0)


def diffuse_term(k_d, light_color, n_dot_l):
    """Twin of ``diffuse_term``: k_d I_l max(N.L, 0)."""
    return _f(k_d) * _f(light_color) * np.maximum(_f(n_dot_l), 0.0)[..., None]


def specular_phong(k_s, light_color, n, l, v, n_s):
    """Twin of ``specular_phong``: k_s I_l (V.R)^n_s, R = 2(N.L)N - L; 0 when N.L <= 0."""
    n, l, v = _f(n), _f(l), _f(v)
    n_dot_l = _dot(n, l)
    r = 2.0 * n_dot_l[..., None] * n - l
    s = specular_power(_dot(v, r), n_s)
    return np.where((n_dot_l > 0)[..., None], _f(k_s) * _f(light_color) * s[..., None], 0.0)


def specular_blinn(k_s, light_color, n, l, v, n_s):
    """Twin of ``specular_blinn``: k_s I_l (N.H)^n_s, H = (L+V)/|L+V|; 0 when N.L <= 0 or H = 0."""
    n, l, v = _f(n), _f(l), _f(v)
    n_dot_l = _dot(n, l)
    h = safe_normalize(l + v)
    s = specular_power(_dot(n, h), n_s)
    return np.where((n_dot_l > 0)[..., None], _f(k_s) * _f(light_color) * s[..., None], 0.0)


def specular_base(model, n, l, v):
    """Twin of ``specular_base``: V.R (Phong) or N.H (Blinn)."""
    n, l, v = _f(n), _f(l), _f(v)
    vr = _dot(v, 2.0 * _dot(n, l)[..., None] * n - l)
    nh = _dot(n, safe_normalize(l + v))
    return np.where(np.asarray(model) == enums.SPECULAR_PHONG, vr, nh)


def specular_term(model, k_s, light_color, n, l, v, n_s):
    """Twin of ``specular_term``: the material's model (per element here)."""
    phong = specular_phong(k_s, light_color, n, l, v, n_s)
    blinn = specular_blinn(k_s, light_color, n, l, v, n_s)
    return np.where((np.asarray(model) == enums.SPECULAR_PHONG)[..., None], phong, blinn)


def get_point_light(light, p):
    """Twin of ``get_point_light``: L = (P_l - P)/d, f_rad(d) range_window(range, d) (the window
    is 1 without a range, as the shader without HAS_RANGE)."""
    to_light = _f(light["position"]) - _f(p)
    d = np.sqrt(_dot(to_light, to_light))
    shape = d.shape
    f_rad = radial_attenuation(light["attenuation"], d) * range_window(light["range"], d)
    return IncidentLight(safe_normalize(to_light), f_rad,
                         np.ones(shape), _bc(light["diffuse"], shape), _bc(light["specular"], shape),
                         _bc(light["ambient"], shape))


def _bc(x, shape):
    return np.broadcast_to(_f(x), shape + (3,))


def get_directional_light(light, p):
    """Twin of ``get_directional_light`` (``p`` only gives the shape): L = direction, f_rad = 1."""
    shape = np.broadcast_shapes(np.shape(light)[:], np.shape(p)[:-1])
    return IncidentLight(_bc(light["direction"], shape), np.ones(shape), np.ones(shape),
                         _bc(light["diffuse"], shape), _bc(light["specular"], shape),
                         _bc(light["ambient"], shape))


def get_spot_light(light, p):
    """Twin of ``get_spot_light``: the point light times f_ang(V_obj . V_light), V_obj = -L."""
    inc = get_point_light(light, p)
    cos_alpha = _dot(-inc.direction, _f(light["direction"]))
    return inc._replace(f_ang=spot_attenuation(cos_alpha, light["cos_cutoff"], light["spot_exponent"]))


def get_incident_light(light, p):
    """Twin of ``get_incident_light``: dispatch on light.kind (per element)."""
    kind = np.asarray(light["kind"])
    pt, di, sp = get_point_light(light, p), get_directional_light(light, p), get_spot_light(light, p)
    shape = pt.f_rad.shape
    kind = np.broadcast_to(kind, shape)
    out = []
    for a, b, c in zip(pt, di, sp):
        a, b, c = np.broadcast_arrays(a, b, c)
        k = kind if a.ndim == len(shape) else kind[..., None]
        out.append(np.where(k == enums.LIGHT_SPOT, c, np.where(k == enums.LIGHT_DIRECTIONAL, b, a)))
    return IncidentLight(*out)


def re_direct(incident, geometry, material):
    """Twin of ``re_direct``: f_rad f_ang (k_a I_l,amb + k_d I_l max(N.L,0) + I_spec)."""
    att = (incident.f_rad * incident.f_ang)[..., None]
    n_dot_l = _dot(geometry.normal, incident.direction)
    diffuse = diffuse_term(material["k_d"], incident.diffuse, n_dot_l)
    specular = specular_term(material["specular_model"], material["k_s"], incident.specular,
                             geometry.normal, incident.direction, geometry.view, material["n_s"])
    return ReflectedLight(att * _f(material["k_a"]) * incident.ambient, att * diffuse, att * specular)


def ambient_emission(material, ambient):
    """Twin of ``ambient_emission``: emission + k_a I_a."""
    return _f(material["emission"]) + _f(material["k_a"]) * _f(ambient)


def view_vector(viewer, p):
    """Twin of ``view_vector``: -P/|P| (local viewer) or +z (infinite viewer)."""
    p = _f(p)
    if int(viewer) == enums.VIEWER_INFINITE:
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape)
    return safe_normalize(-p)


def make_geometry(viewer, p, n):
    """Twin of ``make_geometry``."""
    return Geometry(_f(p), safe_normalize(n), view_vector(viewer, p))


def reflected_sum(r):
    """Twin of ``reflected_sum``."""
    return r.ambient + r.diffuse + r.specular


def add_light(total, light, geometry, material, shadow=None):
    """Twin of ``add_light`` (wgsl/light_loop.wgsl): ``total`` (a ReflectedLight of arrays, added
    to in place, as the WGSL's pointer) += one light's contribution.  A light with shadows
    (shadow_samples > 0) has its diffuse and specular terms, f_rad f_ang (I_diff + I_spec),
    multiplied by its visibility V_l (reference/shadows.py: apply_shadow); ambient and emission
    are not shadowed."""
    r = re_direct(get_incident_light(light, geometry.position), geometry, material)
    if shadow is not None:
        r = apply_shadow(r, light, geometry, shadow)
    total.ambient[...] += r.ambient
    total.diffuse[...] += r.diffuse
    total.specular[...] += r.specular


def shade(geometry, material, frame, lights, shadow=None):
    """Twin of ``shade`` (wgsl/light_loop.wgsl).  The WGSL reads ``frame`` and ``lights`` from its
    bindings; here they are arguments: ``frame`` a Frame record, ``lights`` a (k,) Light array;
    ``shadow``: the visibility term of the lights with shadows (see :func:`add_light`; None: no
    light is shadowed, the pipelines without RAYCAST)."""
    amb = np.broadcast_to(ambient_emission(material, frame["ambient"]), geometry.position.shape).copy()
    result = ReflectedLight(amb, np.zeros_like(amb), np.zeros_like(amb))
    for light in np.asarray(lights)[: int(frame["num_lights"])]:
        add_light(result, light, geometry, material, shadow)
    return result


def shade_points(points, materials, lights, frame):
    """Twin of ``cs_shade_points`` (wgsl/cs_shade_points.wgsl): a ShadeTerms array per point."""
    points = np.asarray(points)
    mat = np.asarray(materials)[points["material"]]
    geometry = make_geometry(frame["viewer"], points["position"], points["normal"])
    out = np.zeros(points.shape, dtype=[(k, np.float64, (4,)) for k in ("total", "ambient", "diffuse", "specular", "factors")])
    all_mask = points["light"] == layout.ALL_LIGHTS
    if all_mask.any():
        g = Geometry(*(x[all_mask] for x in geometry))
        r = shade(g, mat[all_mask], frame, lights)
        out["ambient"][all_mask, :3] = r.ambient
        out["diffuse"][all_mask, :3] = r.diffuse
        out["specular"][all_mask, :3] = r.specular
    one = ~all_mask
    if one.any():
        g = Geometry(*(x[one] for x in geometry))
        m = mat[one]
        light = np.asarray(lights)[points["light"][one]]
        inc = get_incident_light(light, g.position)
        r = re_direct(inc, g, m)
        out["ambient"][one, :3] = ambient_emission(m, frame["ambient"]) + r.ambient
        out["diffuse"][one, :3] = r.diffuse
        out["specular"][one, :3] = r.specular
        out["factors"][one] = np.stack([inc.f_rad, inc.f_ang, _dot(g.normal, inc.direction),
                                        specular_base(m["specular_model"], g.normal, inc.direction, g.view)], -1)
    out["total"] = out["ambient"] + out["diffuse"] + out["specular"]
    return out
