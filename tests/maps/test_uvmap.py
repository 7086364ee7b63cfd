"""Intermediate-surface (two-part) mapping on the GPU (wgsl/uvmap.wgsl) against its float64 twin.

Bound per value: WGSL's allowance for the transcendental (atan2: 4096 ULP of an angle <= pi, i.e.
2048 eps in u; acos: 6.77e-5 absolute, / pi in v) plus the conditioning of the mapping at that
input, measured by the twin itself: the spread of its output over random relative perturbations
of 4 eps |x| of the inputs (the float32 rounding the GPU's dot products into the frame commit,
cancellation included), times 4.  Points on a box face change (the two sides disagree on the face) and u across the wrap
compare modulo 1."""

import numpy as np
import pytest

from wgpu_illum.core import layout
from wgpu_illum.core.constants import workgroups
from wgpu_illum.gpu import bindings
from wgpu_illum.reference import uvmap as U

EPS = 2.0 ** -23


def _run(ctx, m, pn):
    S = ctx.wgpu.BufferUsage
    module, _ = ctx.shader("cs_uvmap_points.wgsl", ())
    pipe = ctx.pipeline(("cs_uvmap_points",), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_uvmap_points"}))
    n = pn.shape[0]
    ub, pb = ctx.buffer(m, S.UNIFORM), ctx.buffer(pn, S.STORAGE)
    ob = ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
        "cs_uvmap_points.wgsl", 0, (), {"mapping": ub, "pn": pb, "uvs": ob}))
    ctx.run_compute(pipe, [bg], workgroups(n), "cs_uvmap_points")
    return np.frombuffer(ctx.read_buffer(ob), np.float32).reshape(n, 4).astype(np.float64)


def _mapping(surface, omap):
    m = layout.zeros("UvMapping")
    m["center"], m["size"], m["radius"] = (0.1, -0.2, 0.05), 2.0, 0.8
    a = np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]])
    q, _ = np.linalg.qr(a.T)                              # an orthonormal, tilted frame
    m["axis_u"], m["axis_v"], m["axis_w"] = q[:, 0], q[:, 1], q[:, 2]
    m["surface"], m["omap"] = U.SURFACES[surface], U.OMAPS[omap]
    return m


@pytest.mark.parametrize("surface", list(U.SURFACES))
@pytest.mark.parametrize("omap", list(U.OMAPS))
def test_intermediate_uv_matches_twin(ctx, surface, omap):
    rng = np.random.default_rng(5)
    n = 20000
    pn = np.zeros((n, 2, 4), np.float32)
    pn[:, 0, :3] = rng.normal(size=(n, 3))
    nn = rng.normal(size=(n, 3))
    pn[:, 1, :3] = nn / np.linalg.norm(nn, axis=1, keepdims=True)
    m = _mapping(surface, omap)
    P, N = pn[:, 0, :3].astype(np.float64), pn[:, 1, :3].astype(np.float64)
    g = _run(ctx, m, pn)
    r = U.intermediate_uv(m, P, N)
    spread = np.zeros_like(r)
    for _ in range(8):
        # absolute perturbations of 4 eps |x| in a random direction: the dot products into the
        # mapping's frame err by that much whatever the components (cancellation included)
        dp = P + 4 * EPS * np.linalg.norm(P, axis=1, keepdims=True) * rng.choice([-1, 1], P.shape)
        dn = N + 4 * EPS * np.linalg.norm(N, axis=1, keepdims=True) * rng.choice([-1, 1], N.shape)
        d = np.abs(U.intermediate_uv(m, dp, dn) - r)
        if surface in ("cylinder", "sphere"):
            d[:, 0] = np.minimum(d[:, 0], np.abs(1 - d[:, 0]))          # u wraps
        spread = np.maximum(spread, d)
    allow = 64 * EPS * (1 + np.abs(r))                      # float32 arithmetic on |uv|-sized values
    if surface in ("cylinder", "sphere"):
        allow[:, 0] += 2048 * EPS
    if surface == "sphere":
        # acos: the worse of 6.77e-5 absolute and atan2's 4096 ULP (of a result <= pi), over pi
        allow[:, 1] += max(6.77e-5, 4096 * EPS * np.pi) / np.pi
    bound = 4 * spread + allow
    d = np.abs(g[:, :2] - r)
    if surface in ("cylinder", "sphere"):
        d[:, 0] = np.minimum(d[:, 0], np.abs(1 - d[:, 0]))              # the wrap
    same_face = True
    if surface == "box":
        same_face = g[:, 2] == U.box_face(U.surface_point(m, P, N))
        assert same_face.mean() > 0.999
    tangent = np.zeros(n, bool)
    if omap == "object_normal" and surface in ("cylinder", "sphere"):
        # the ray grazes the surface (discriminant within rounding of 0): hit or miss both accepted
        q = U.to_local(m, P - m["center"].astype(np.float64))
        dd = U.to_local(m, N)
        k = 2 if surface == "cylinder" else 3
        a, b = np.sum(dd[:, :k] ** 2, -1), np.sum(q[:, :k] * dd[:, :k], -1)
        c = np.sum(q[:, :k] ** 2, -1) - float(m["radius"]) ** 2
        tangent = np.abs(b * b - a * c) <= 64 * EPS * (b * b + np.abs(a * c))
        tangent |= np.abs(-b + np.sqrt(np.maximum(b * b - a * c, 0))) <= 64 * EPS * (np.abs(b) + 1)   # t ~ 0
    ok = (d <= bound).all(-1) | ~np.asarray(same_face) | tangent
    assert ok.all(), (d[~ok][:3], bound[~ok][:3])


def test_cylinder_mapping_of_a_cylinder_is_its_parametrisation():
    # a point at angle phi and height h on a cylinder around w maps to u = phi / 2pi + 1/2,
    # v = 1/2 - h / size, for every O-mapping (the surface is its own intermediate surface)
    m = _mapping("cylinder", "surface_normal")
    phi = np.linspace(-3.1, 3.1, 50)
    h = np.linspace(-0.9, 0.9, 50)
    F = np.stack([m["axis_u"], m["axis_v"], m["axis_w"]], -1).astype(np.float64)
    local = np.stack([0.8 * np.cos(phi), 0.8 * np.sin(phi), h], -1)
    P = local @ F.T + m["center"]
    N = np.stack([np.cos(phi), np.sin(phi), 0 * h], -1) @ F.T
    for om in U.OMAPS:
        m["omap"] = U.OMAPS[om]
        uv = U.intermediate_uv(m, P, N)
        # (the frame is stored in float32: 1e-7 relative)
        np.testing.assert_allclose(uv[:, 0], phi / (2 * np.pi) + 0.5, atol=1e-6)
        np.testing.assert_allclose(uv[:, 1], 0.5 - h / 2.0, atol=1e-6)
