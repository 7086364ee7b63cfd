"""Error bounds for the WGSL model, derived from WGSL's accuracy rules.

For each shading point and term this computes an absolute bound B such that a conforming WGSL
implementation's float32 result g satisfies |g - r| <= B, where r is the float64 reference
(``lighting.py``) at the same (float32) inputs.  The bound is propagated through the model
operation by operation, with the allowances of the WGSL spec ("Accuracy of Concrete Floating
Point Expressions"; eps = 2^-23 is one ULP at 1):

======================  =========================================================================
operation               allowance used
======================  =========================================================================
``+ - *``               correctly rounded: relative 1 eps (0.5 ULP, taken as 1 for either neighbour)
``x / y``               2.5 eps
``inverseSqrt``         2 eps;  ``sqrt`` = 1/inverseSqrt: 4.5 eps plus half the input's
``safe_normalize(v)``   v/m (2.5), dot (3 + 2*2.5), inverseSqrt (2 + half of 8), product (1):
                        10 eps in direction for an exact input; 2|dv|/|v| more for an input error dv
``dot(a, b)``           |da| + |db| + 3 eps for unit vectors
``length``              7 eps relative (dot 5, sqrt of it)
``range_window``        :func:`range_window_error` (glTF's window; none without a range)
``pow(x, y)``           exp2(y log2 x): log2 absolute 2^-21 on [0.5, 2], else 3 ULP; exp2 (3 + 2|t|)
                        ULP; an input error dx adds expm1(|y| dx / x)
flush to zero           any denormal input or output: an absolute 2^-126 per operation
======================  =========================================================================

Where the model is discontinuous (specular switching on at N.L = 0, the cone edge, x^0 at x = 0),
a point whose input interval straddles the discontinuity accepts both sides: its bound is widened
to cover the value on the other side (such points are counted as ``ambiguous``).  Nothing here is
tuned to make a test pass: the tests hold the GPU to exactly these numbers.

Inputs ``dp`` (absolute error of P) and ``dn`` (error of N relative to |N|) let callers add the
error of values the GPU computed before shading (vertex transform, attribute interpolation).
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.reference import lighting as ref

EPS = 2.0 ** -23
LOG2_ABS = 2.0 ** -21
FLUSH = 2.0 ** -126 * 16        # a handful of flushed denormals


def _f(x):
    return np.asarray(x, dtype=np.float64)


def _norm(v):
    return np.sqrt(np.sum(_f(v) ** 2, axis=-1))


def pow_error(x, y):
    """Relative error allowed for pow(x, y) = exp2(y log2 x), x > 0, exact inputs."""
    x = np.maximum(_f(x), 1e-300)
    y = np.abs(_f(y))
    lg = np.log2(x)
    dlog = np.where((x >= 0.5) & (x <= 2.0), LOG2_ABS, 3 * EPS * np.abs(lg))
    t = y * np.abs(lg)
    return np.expm1(np.log(2.0) * (y * dlog + EPS * t)) + (3 + 2 * t) * EPS


def power_bound(x, dx, n):
    """Absolute bound on specular_power(x, n) when x carries an absolute error dx.

    Returns (value, bound, ambiguous): ambiguous where [x - dx, x + dx] contains 0 (the result may be
    0 or the positive branch)."""
    x, dx, n = _f(x), _f(dx), _f(n)
    val = ref.specular_power(x, n)
    hi = ref.specular_power(np.minimum(x + dx, 1.0), n)          # largest value in the interval
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rel = np.expm1(np.minimum(n * dx / np.where(x > 0, x, 1.0), 700.0)) + pow_error(x, n)
    ambiguous = (x - dx <= 0) & (x + dx > 0)
    bound = np.where(ambiguous, hi * (1 + pow_error(np.maximum(x + dx, 1e-30), n)) + val * rel,
                     np.where(x > 0, val * rel, 0.0))
    return val, np.nan_to_num(bound, nan=np.inf, posinf=np.inf) + FLUSH, ambiguous


def range_window_error(light_range, d, e_d):
    """Absolute bound on the GPU's range_window(range, d) times f_rad's rounding, for d with a
    relative error e_d (0 without a range):  q = d / range: e_q = e_d + 2.5 eps;  q^4 = (q q)(q q):
    4 e_q + 3 eps;  t = clamp(1 - q^4, 0, 1): dt = q^4 (4 e_q + 3 eps) + eps (the subtraction's
    rounding; the clamp only shrinks it; 0 where q^4 >= 2, where both sides are 0);  w = t t:
    (2 t + dt) dt + eps (t + dt)^2;  the product f_rad w: eps w more.  Continuous at d = range
    (w ~ 16 (1 - q)^2 there), so a point the GPU puts on the other side costs at most dt^2."""
    r, d, e_d = _f(light_range), _f(d), _f(e_d)
    has = r > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q4 = (d / np.where(has, r, 1.0)) ** 4
        t = np.clip(1.0 - q4, 0.0, 1.0)
        dt = np.where(q4 < 2.0, q4 * (4 * (e_d + 2.5 * EPS) + 3 * EPS) + EPS, 0.0)
        dw = (2 * t + dt) * dt + EPS * (t + dt) ** 2 + EPS * t * t
    return np.where(has, np.nan_to_num(dw, nan=np.inf, posinf=np.inf), 0.0)


def single_light_bounds(p, n, light, material, frame, dp=0.0, dn=0.0, view=None):
    """Bounds of one light's contribution at points p with (unnormalised) normals n; ``view``:
    given unit view vectors (…, 3) instead of the frame's viewer (the ray tracer's secondary
    rays, V = -d, normalised on both sides from the same float32 d: 4 eps).

    Returns a dict of (…, 3) absolute bounds 'ambient' (the per-light ambient), 'diffuse',
    'specular', and the reference values with the same keys plus 'ambiguous' (…,) bool."""
    with np.errstate(all="ignore"):      # inf * 0 at a light exactly on the point: bound inf, as meant
        return _single_light_bounds(p, n, light, material, frame, dp, dn, view)


def _single_light_bounds(p, n, light, material, frame, dp, dn, view=None):
    p, n = _f(p), _f(n)
    dp, dn = np.broadcast_to(_f(dp), p.shape[:-1]), np.broadcast_to(_f(dn), p.shape[:-1])
    viewer = int(frame["viewer"])
    kind = np.broadcast_to(np.asarray(light["kind"]), p.shape[:-1])
    geometry = ref.make_geometry(viewer, p, n)
    if view is not None:
        geometry = geometry._replace(view=_f(view))
    inc = ref.get_incident_light(light, p)

    nn = _norm(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        dN = np.where(nn > 0, 10 * EPS + 2 * dn, 0.0)
        if view is not None:
            dV = np.full(p.shape[:-1], 4 * EPS)
        elif viewer == enums.VIEWER_INFINITE:
            dV = np.zeros(p.shape[:-1])
        else:
            dV = 11 * EPS + 2 * dp / _norm(p)
        to_light = _f(light["position"]) - p
        d = _norm(to_light)
        is_dir = kind == enums.LIGHT_DIRECTIONAL
        dL = np.where(is_dir, 0.0, 11 * EPS + 2 * dp / d)
        e_d = 7 * EPS + dp / d
        e_rad = np.where(is_dir, 0.0, 2 * e_d + 6.5 * EPS)
        f_rad0 = np.where(is_dir, 1.0, ref.radial_attenuation(light["attenuation"], d))
        d_win = np.where(is_dir, 0.0, range_window_error(light["range"], d, e_d))

        # spot factor: value inside the cone (even where the reference is outside) and its error
        axis = _f(light["direction"])
        cos_a = np.sum(-inc.direction * axis, -1)
        dcos = dL * _norm(axis) + 3 * EPS
        expo = np.broadcast_to(_f(light["spot_exponent"]), cos_a.shape)
        cut = np.broadcast_to(_f(light["cos_cutoff"]), cos_a.shape)
        inside_val, inside_b, _ = power_bound(cos_a, dcos, expo)
        inside_val = np.where(expo == 0, 1.0, inside_val)
        e_ang_inside = np.where(expo == 0, 0.0, inside_b / np.maximum(inside_val, 1e-300))
        is_spot = kind == enums.LIGHT_SPOT
        cone_amb = is_spot & (np.abs(cos_a - cut) <= dcos)
        f_ang = inc.f_ang
        e_ang = np.where(is_spot & (f_ang > 0), e_ang_inside, 0.0)
        att = inc.f_rad * f_ang
        att_inside = inc.f_rad * np.where(is_spot, inside_val, 1.0)
        e_att = e_rad + e_ang + EPS
        # the range window's absolute error, at the largest f_ang the GPU may take
        f_ang_hi = np.where(is_spot, np.maximum(inside_val, f_ang) * (1 + e_ang_inside), 1.0)
        W = np.where(d_win > 0, f_rad0 * f_ang_hi * d_win * (1 + e_att), 0.0)[..., None]

        ndl = np.sum(geometry.normal * inc.direction, -1)
        dndl = dN + dL + 3 * EPS
        ndl_amb = np.abs(ndl) <= dndl

        # specular base and its error
        w = inc.direction + geometry.view
        s = _norm(w)
        dH = np.where(s > 0, 2 * (dL + dV + EPS * s) / s + 10 * EPS, np.inf)
        nh = np.sum(geometry.normal * ref.safe_normalize(w), -1)
        dnh = dN + dH + 3 * EPS
        vr = np.sum(geometry.view * (2 * ndl[..., None] * geometry.normal - inc.direction), -1)
        dR = 2 * dndl + 2 * np.abs(ndl) * dN + dL + 9 * EPS
        dvr = dV + dR + 3 * EPS
    model = np.broadcast_to(np.asarray(material["specular_model"]), ndl.shape)
    phong = model == enums.SPECULAR_PHONG
    x = np.where(phong, vr, nh)
    dx = np.where(phong, dvr, dnh)
    n_s = np.broadcast_to(_f(material["n_s"]), x.shape)
    sp, sp_b, sp_amb = power_bound(x, np.nan_to_num(dx, nan=np.inf), n_s)

    kd_i = _f(material["k_d"]) * inc.diffuse
    ks_i = _f(material["k_s"]) * inc.specular
    ka_i = _f(material["k_a"]) * inc.ambient
    A = att[..., None]
    Ai = att_inside[..., None]
    E = e_att[..., None]

    pos = np.maximum(ndl, 0.0)[..., None]
    diffuse = A * kd_i * pos
    b_diff = A * kd_i * (dndl[..., None] + pos * (E + 3 * EPS))
    lit = (ndl > 0)[..., None]
    spec_core = ks_i * sp[..., None]
    specular = np.where(lit, A * spec_core, 0.0)
    b_spec = A * ks_i * (sp[..., None] * (E + 3 * EPS) + sp_b[..., None])
    # N.L straddles 0: the GPU may switch the specular on or off
    b_spec = np.where(ndl_amb[..., None], b_spec + A * spec_core * (1 + E), np.where(lit, b_spec, 0.0))
    amb_l = A * ka_i
    b_amb = amb_l * (E + 3 * EPS)
    # cone edge: the GPU may put the point on either side
    cone = cone_amb[..., None]
    b_diff = np.where(cone, b_diff + Ai * kd_i * (pos + dndl[..., None]) * (1 + E + e_ang_inside[..., None]), b_diff)
    b_spec = np.where(cone, b_spec + Ai * ks_i * (sp[..., None] + sp_b[..., None]) * (1 + E + e_ang_inside[..., None]), b_spec)
    b_amb = np.where(cone, b_amb + Ai * ka_i * (1 + E + e_ang_inside[..., None]), b_amb)
    b_diff = b_diff + W * kd_i * (pos + dndl[..., None])
    b_spec = b_spec + W * ks_i * (sp[..., None] + sp_b[..., None])
    b_amb = b_amb + W * ka_i
    fix = lambda b: np.nan_to_num(b, nan=np.inf, posinf=np.inf) + FLUSH
    b_frad = inc.f_rad * e_rad + np.where(d_win > 0, f_rad0 * d_win * (1 + e_rad), 0.0)
    b_fang = np.where(cone_amb, np.maximum(inside_val, f_ang) * (1 + e_ang_inside), f_ang * e_ang)
    return {"ambient": fix(b_amb), "diffuse": fix(b_diff), "specular": fix(b_spec),
            "f_rad": fix(b_frad), "f_ang": fix(b_fang),
            "ambient_value": amb_l, "diffuse_value": diffuse, "specular_value": specular,
            "ambiguous": ndl_amb | cone_amb | (sp_amb & lit[..., 0])}


def shade_bounds(p, n, material, frame, lights, dp=0.0, dn=0.0, view=None):
    """Bounds of ``shade`` (all lights): dict with (…, 3) 'ambient', 'diffuse', 'specular', 'total'
    and (…,) 'ambiguous'; ``view`` as single_light_bounds."""
    p = _f(p)
    ae = ref.ambient_emission(material, frame["ambient"])
    b_amb = np.broadcast_to(2 * EPS * ae, p.shape).copy()
    b_dif = np.zeros(p.shape)
    b_spe = np.zeros(p.shape)
    mag = np.broadcast_to(np.abs(ae), p.shape).copy()
    amb = np.zeros(p.shape[:-1], bool)
    lights = np.asarray(lights)[: int(frame["num_lights"])]
    for light in lights:
        b = single_light_bounds(p, n, light, material, frame, dp, dn, view)
        b_amb += b["ambient"]
        b_dif += b["diffuse"]
        b_spe += b["specular"]
        mag += np.abs(b["ambient_value"]) + np.abs(b["diffuse_value"]) + np.abs(b["specular_value"])
        amb |= b["ambiguous"]
    k = 3 * len(lights) + 2               # additions in the light loop and reflected_sum
    total = b_amb + b_dif + b_spe + k * EPS * (mag + b_amb + b_dif + b_spe)
    return {"ambient": b_amb + len(lights) * EPS * mag, "diffuse": b_dif + len(lights) * EPS * mag,
            "specular": b_spe + len(lights) * EPS * mag, "total": total, "ambiguous": amb}


def shade_points_bounds(points, materials, lights, frame):
    """Bounds for ``cs_shade_points``: dict of (n, 3) per term + 'ambiguous' (n,)."""
    points = np.asarray(points)
    mat = np.asarray(materials)[points["material"]]
    n = len(points)
    out = {k: np.zeros((n, 3)) for k in ("total", "ambient", "diffuse", "specular")}
    out["ambiguous"] = np.zeros(n, bool)
    out["f_rad"] = np.zeros(n)
    out["f_ang"] = np.zeros(n)
    all_mask = points["light"] == layout.ALL_LIGHTS
    if all_mask.any():
        b = shade_bounds(points["position"][all_mask], points["normal"][all_mask], mat[all_mask], frame, lights)
        for k in ("total", "ambient", "diffuse", "specular", "ambiguous"):
            out[k][all_mask] = b[k]
    one = ~all_mask
    if one.any():
        m = mat[one]
        light = np.asarray(lights)[points["light"][one]]
        b = single_light_bounds(points["position"][one], points["normal"][one], light, m, frame)
        ae = ref.ambient_emission(m, frame["ambient"])
        vals = np.abs(ae) + np.abs(b["ambient_value"]) + np.abs(b["diffuse_value"]) + np.abs(b["specular_value"])
        out["ambient"][one] = b["ambient"] + 2 * EPS * np.abs(ae) + EPS * vals
        out["diffuse"][one] = b["diffuse"]
        out["specular"][one] = b["specular"]
        out["total"][one] = out["ambient"][one] + b["diffuse"] + b["specular"] + 3 * EPS * (vals + out["ambient"][one] + b["diffuse"] + b["specular"])
        out["ambiguous"][one] = b["ambiguous"]
        out["f_rad"][one] = b["f_rad"]
        out["f_ang"][one] = b["f_ang"]
    return out
