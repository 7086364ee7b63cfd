"""``shading = "auto"``: per object, Gouraud where it meets an error budget, else Phong.

Gouraud samples the model at the vertices and interpolates linearly; Phong evaluates it per
fragment.  Between two vertices whose shading directions differ by an angle D, linear
interpolation of a function f(theta) errs by at most D^2/8 max|f''| (the interpolation error of a
C2 function).  For the model's terms, as functions of the angle theta to their peak:

    diffuse   k_d I_l cos(theta)           |f''| <= k_d I_l, plus the kink of max(N.L, 0) at the
                                            terminator: D/4 k_d I_l
    Blinn     k_s I_l cos^n(theta_h)        |f''| <= k_s I_l n  (at the peak); theta_h = theta/2..theta
    Phong     k_s I_l cos^n(theta_r)        |f''| <= k_s I_l n; R turns twice as fast as N: D_r = 2 D

and the specular's jump where it switches on at N.L = 0 (at most (N.H)^n there, N.H <=
sin(theta_LV / 2) for Blinn, V.R = -cos theta_LV for Phong), each times the largest f_rad on the
object, and never more than the term's own maximum (k I_l f_rad).  D is the angular spread across one triangle edge: the largest angle between the
(eye-space) normals of an edge's two vertices, plus the angle the edge subtends seen from the
light (local lights) and from the eye (local viewer).  The predicted error is the sum over lights;
the object is drawn Gouraud when it is <= the budget (``Scene.auto_error``, default 1/255: one
8-bit step), else Phong.

The estimate is an upper bound in the small-angle regime it models; ``conform.autocheck.validate`` measures the real
Gouraud error (against the per-fragment image) on a set of scenes, and the bench plots where auto
lands.  What it does not see: the texture of a highlight narrower than a triangle that falls
between vertices is captured (n D^2 grows), but attenuation varying across the object is taken at
its maximum, which overestimates.
"""

from __future__ import annotations

import math

import numpy as np

from wgpu_illum.core import enums
from wgpu_illum.core.constants import ATTEN_DENOM_MIN
from wgpu_illum.core.geometry import bounding_sphere
from wgpu_illum.mesh.normals import edge_spread

DEFAULT_BUDGET = 1.0 / 255.0


def predicted_gouraud_error(obj, lights, frame, spread=None) -> float:
    """Upper estimate of max |Gouraud - Phong| on ``obj`` (an ObjectPlan), linear units."""
    ang, edge = spread or edge_spread(obj.mesh)
    m3 = obj.model_view[:3, :3]
    sv = np.linalg.svd(m3, compute_uv=False)
    kappa = float(sv.max() / max(sv.min(), 1e-300))   # normals' angles grow at most by the condition number
    edge_eye = edge * float(sv.max())
    c, r = bounding_sphere(obj.mesh, obj.model_view)
    m = obj.record["material"]
    kd, ks, n_s = float(m["k_d"].max()), float(m["k_s"].max()), float(m["n_s"])
    phong = int(m["specular_model"]) == enums.SPECULAR_PHONG
    d_eye = max(float(np.linalg.norm(c)) - r, 1e-9)
    view_turn = 0.0 if int(frame["viewer"]) == enums.VIEWER_INFINITE else min(edge_eye / d_eye, math.pi)
    total = 0.0
    for l in lights:
        if int(l["kind"]) == enums.LIGHT_DIRECTIONAL:
            f, light_turn = 1.0, 0.0
        else:
            d = max(float(np.linalg.norm(c - l["position"].astype(np.float64))) - r, 0.0)
            a = l["attenuation"].astype(np.float64)
            f = 1.0 / max(a[0] + a[1] * d + a[2] * d * d, ATTEN_DENOM_MIN)
            light_turn = min(edge_eye / max(d, 1e-9), math.pi)
        D = min(kappa * ang, math.pi) + light_turn
        diff_max = kd * float(l["diffuse"].max()) * f
        # smooth part D^2/8 |f''| plus the terminator: max(N.L, 0) has a kink (error D/4 of a
        # linear interpolation across it)
        diff = min(diff_max * (D * D / 8.0 + D / 4.0), diff_max)
        Ds = (2.0 * D if phong else D) + view_turn
        spec_max = ks * float(l["specular"].max()) * f
        # the specular switches on at N.L = 0 with a jump: at most (N.H)^n <= sin(theta_LV/2)^n
        # (Blinn) or max(-cos theta_LV, 0)^n (Phong), theta_LV the angle between L and V at the centre
        if int(l["kind"]) == enums.LIGHT_DIRECTIONAL:
            Lc = l["direction"].astype(np.float64)
        else:
            Lc = l["position"].astype(np.float64) - c
        Vc = np.array([0.0, 0.0, 1.0]) if int(frame["viewer"]) == enums.VIEWER_INFINITE else -c
        cos_lv = float(np.dot(Lc, Vc) / max(np.linalg.norm(Lc) * np.linalg.norm(Vc), 1e-300))
        theta_lv = math.acos(max(-1.0, min(1.0, cos_lv))) + D + view_turn
        jump_base = max(-math.cos(min(theta_lv, math.pi)), 0.0) if phong else math.sin(min(theta_lv, math.pi) / 2)
        jump = spec_max * (jump_base ** n_s if n_s > 0 else 1.0)
        spec = min(spec_max * max(n_s, 1.0) * Ds * Ds / 8.0 + jump, spec_max) if ks > 0 else 0.0
        total += diff + spec
    return total


def choose(obj, lights, frame, budget: float, spread=None) -> tuple[str, float]:
    """("gouraud" | "phong", predicted error)."""
    e = predicted_gouraud_error(obj, lights, frame, spread)
    return ("gouraud" if e <= budget else "phong"), e
