"""Tests of wgpu_illum.mesh: primitives, normals and mesh-file loading (CPU only)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wgpu_illum.scene import declaration as scene_mod
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.enums import NORMAL_MODES
from wgpu_illum.mesh.data import MAX_TRIANGLES, MeshData
from wgpu_illum.mesh.loaders import load_mesh
from wgpu_illum.mesh.normals import prepare_mesh, vertex_normals
from wgpu_illum.mesh.primitives import PRIMITIVE_DEFAULTS, make_primitive

trimesh = pytest.importorskip("trimesh")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------

def total_area(mesh: MeshData) -> float:
    p = mesh.positions.astype(np.float64)[mesh.faces.astype(np.intp)]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()


def signed_volume(mesh: MeshData) -> float:
    p = mesh.positions.astype(np.float64)[mesh.faces.astype(np.intp)]
    return np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0


def face_normals(mesh: MeshData) -> np.ndarray:
    """(m, 3) float64 unit geometric normals cross(p1 - p0, p2 - p0) / |...| of the mesh's faces,
    zero for a zero-area face (|cross| <= 1e-10 x longest edge^2, the rule of mesh.normals)."""
    p = mesh.positions.astype(np.float64)[mesh.faces.astype(np.intp)]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 2] - p[:, 1]], axis=1)
    cross = np.cross(e[:, 0], e[:, 1])
    mag = np.linalg.norm(cross, axis=1)
    valid = mag > 1e-10 * np.max(np.einsum("mij,mij->mi", e, e), axis=1)
    out = np.zeros_like(cross)
    out[valid] = cross[valid] / mag[valid, None]
    return out


def assert_outward(mesh: MeshData):
    """Every non-degenerate face's geometric normal agrees with its vertices' analytic normals."""
    fn = face_normals(mesh)
    nondegenerate = np.linalg.norm(fn, axis=1) > 0
    assert nondegenerate.all(), "primitives should not contain zero-area faces"
    vn = mesh.normals.astype(np.float64)[mesh.faces.astype(np.intp)]      # (m, 3, 3)
    dots = np.einsum("ij,ikj->ik", fn, vn)
    assert (dots > 0).all(), f"inward face(s): min dot {dots.min()}"


def assert_closed_consistent(mesh: MeshData):
    """After welding bit-identical positions, every directed edge occurs exactly once and its
    reverse occurs too: the surface is closed and consistently oriented."""
    p = mesh.positions + np.float32(0.0)
    _, inv = np.unique(p, axis=0, return_inverse=True)
    f = inv.reshape(-1)[mesh.faces.astype(np.intp)]
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    keys = edges[:, 0].astype(np.int64) * (f.max() + 1) + edges[:, 1]
    rev = edges[:, 1].astype(np.int64) * (f.max() + 1) + edges[:, 0]
    uniq, counts = np.unique(keys, return_counts=True)
    assert counts.max() == 1, "a directed edge is used twice (inconsistent winding)"
    assert np.isin(rev, uniq).all(), "an edge has no opposite half-edge (hole)"


def assert_unit(normals, atol=1e-6):
    np.testing.assert_allclose(np.linalg.norm(normals.astype(np.float64), axis=1), 1.0,
                               atol=atol)


# --------------------------------------------------------------------------------------------
# primitives: structure, winding, normals
# --------------------------------------------------------------------------------------------

PRIMITIVE_CASES = [
    ("sphere", {}),
    ("sphere", {"radius": 2.5, "segments": 3, "rings": 2}),
    ("sphere", {"radius": 0.1, "segments": 17, "rings": 9}),
    ("plane", {}),
    ("plane", {"size": (3, 0.5), "divisions": (4, 7)}),
    ("box", {}),
    ("box", {"size": (1, 2, 3), "divisions": (2, 3, 4)}),
    ("box", {"size": 2, "divisions": 5}),
    ("cylinder", {}),
    ("cylinder", {"radius": 2, "height": 0.3, "segments": 3, "rings": 4}),
    ("cylinder", {"caps": False, "segments": 7}),
    ("torus", {}),
    ("torus", {"major_radius": 3, "minor_radius": 2.9, "major_segments": 3,
               "minor_segments": 3}),
]


def test_kinds_and_modes_match_scene_model():
    assert set(PRIMITIVE_DEFAULTS) == set(scene_mod.PRIMITIVE_KINDS)
    assert tuple(NORMAL_MODES) == tuple(scene_mod.NORMAL_MODES)


@pytest.mark.parametrize("kind,params", PRIMITIVE_CASES)
def test_primitive_dtypes_winding_and_normals(kind, params):
    m = make_primitive(kind, params)
    n = len(m.positions)
    assert m.positions.dtype == np.float32 and m.positions.shape == (n, 3)
    assert m.normals.dtype == np.float32 and m.normals.shape == (n, 3)
    assert m.faces.dtype == np.uint32 and m.faces.shape[1] == 3 and len(m.faces) > 0
    assert m.uvs is not None and m.uvs.dtype == np.float32 and m.uvs.shape == (n, 2)
    assert m.uvs.min() >= 0 and m.uvs.max() <= 1
    assert m.normals_from_file is True
    assert int(m.faces.max()) < n
    assert np.unique(m.faces.astype(np.int64)).size == n, "unused vertices"
    assert_unit(m.normals)
    assert_outward(m)


@pytest.mark.parametrize("kind,params", [c for c in PRIMITIVE_CASES if c[0] != "plane"
                                         and c[1].get("caps", True)])
def test_closed_primitives_are_watertight_and_outward(kind, params):
    m = make_primitive(kind, params)
    assert_closed_consistent(m)
    assert signed_volume(m) > 0


def test_plane_faces_up_with_exact_area_and_bounds():
    m = make_primitive("plane", {"size": (3, 0.5), "divisions": (4, 7)})
    np.testing.assert_array_equal(m.normals, np.tile([0, 1, 0], (len(m.normals), 1)))
    np.testing.assert_allclose(face_normals(m), np.tile([0, 1, 0], (len(m.faces), 1)))
    assert len(m.faces) == 2 * 4 * 7
    assert total_area(m) == pytest.approx(1.5, rel=1e-6)
    lo, hi = m.bounds()
    np.testing.assert_allclose(lo, [-1.5, 0, -0.25], atol=1e-7)
    np.testing.assert_allclose(hi, [1.5, 0, 0.25], atol=1e-7)


def test_sphere_vertices_on_sphere_and_analytic_normals():
    r = 2.5
    m = make_primitive("sphere", {"radius": r, "segments": 24, "rings": 12})
    d = np.linalg.norm(m.positions.astype(np.float64), axis=1)
    np.testing.assert_allclose(d, r, rtol=1e-6)
    np.testing.assert_allclose(m.normals, m.positions / r, atol=1e-6)
    # (rings - 1) x (segments + 1) ring vertices (seam duplicated) + one pole vertex per
    # segment at each pole; 2 S (R - 1) triangles
    assert len(m.positions) == 11 * 25 + 2 * 24
    assert len(m.faces) == 2 * 24 * 11
    # the inscribed polyhedron is inside the sphere
    assert total_area(m) < 4 * math.pi * r * r
    assert 0.95 * 4 / 3 * math.pi * r ** 3 < signed_volume(m) < 4 / 3 * math.pi * r ** 3
    # u around, v from +y pole (0) to -y pole (1)
    top = m.uvs[:, 1] == 0
    np.testing.assert_allclose(m.positions[top], np.tile([0, r, 0], (top.sum(), 1)), atol=1e-6)
    bottom = m.uvs[:, 1] == 1
    np.testing.assert_allclose(m.positions[bottom], np.tile([0, -r, 0], (bottom.sum(), 1)),
                               atol=1e-6)
    lo, hi = m.bounds()
    np.testing.assert_allclose(hi[1], r, rtol=1e-6)
    np.testing.assert_allclose(lo[1], -r, rtol=1e-6)


def test_box_area_volume_and_hard_normals():
    x, y, z = 1.0, 2.0, 3.0
    m = make_primitive("box", {"size": (x, y, z), "divisions": (2, 3, 4)})
    assert total_area(m) == pytest.approx(2 * (x * y + y * z + z * x), rel=1e-6, abs=1e-6)
    assert signed_volume(m) == pytest.approx(x * y * z, rel=1e-6)
    # every vertex normal is an axis, equal to its face's geometric normal
    fn = face_normals(m)
    for k in range(3):
        np.testing.assert_allclose(m.normals[m.faces[:, k]], fn, atol=1e-6)
    assert set(map(tuple, np.abs(m.normals).astype(int))) == {(1, 0, 0), (0, 1, 0), (0, 0, 1)}
    # separate vertices per side: 6 sides of (d1 + 1)(d2 + 1) vertices
    assert len(m.positions) == 2 * (3 * 4 + 4 * 5 + 3 * 5)
    lo, hi = m.bounds()
    np.testing.assert_allclose(lo, [-0.5, -1, -1.5])
    np.testing.assert_allclose(hi, [0.5, 1, 1.5])


def test_cylinder_exact_polygonal_area_and_normals():
    r, h, s = 0.7, 1.3, 9
    m = make_primitive("cylinder", {"radius": r, "height": h, "segments": s, "rings": 3})
    side = s * 2 * r * math.sin(math.pi / s) * h
    cap = 0.5 * s * r * r * math.sin(2 * math.pi / s)
    assert total_area(m) == pytest.approx(side + 2 * cap, rel=1e-6)
    radial = np.abs(m.normals[:, 1]) < 1e-7
    caps = np.abs(np.abs(m.normals[:, 1]) - 1) < 1e-7
    assert (radial | caps).all()
    p = m.positions.astype(np.float64)
    np.testing.assert_allclose(m.normals[radial][:, [0, 2]], p[radial][:, [0, 2]] / r, atol=1e-6)
    np.testing.assert_allclose(np.abs(p[caps][:, 1]), h / 2, rtol=1e-6)
    np.testing.assert_array_equal(np.sign(m.normals[caps][:, 1]), np.sign(p[caps][:, 1]))
    open_ = make_primitive("cylinder", {"radius": r, "height": h, "segments": s, "caps": False})
    assert total_area(open_) == pytest.approx(side, rel=1e-6)
    assert len(open_.faces) == 2 * s


def torus_polyhedral_area(R, r, M, N):
    """Exact area of the tessellated torus.  Each grid quad is an isosceles trapezoid (mirror
    symmetric about the half-way meridian plane), hence planar, with parallel sides
    2 rho_j sin(dphi/2), 2 rho_j+1 sin(dphi/2) (rho = R + r cos psi) and height
    sqrt((cos(dphi/2) drho)^2 + dz^2)."""
    psi = 2 * np.pi * np.arange(N + 1) / N
    rho, z = R + r * np.cos(psi), r * np.sin(psi)
    half = np.pi / M
    a = 2 * rho * np.sin(half)
    height = np.hypot(np.cos(half) * np.diff(rho), np.diff(z))
    return M * np.sum(0.5 * (a[:-1] + a[1:]) * height)


@pytest.mark.parametrize("R,r,M,N", [(1.0, 0.25, 64, 32), (2.0, 1.5, 7, 5), (1, 0.5, 3, 3)])
def test_torus_area_against_closed_form(R, r, M, N):
    m = make_primitive("torus", {"major_radius": R, "minor_radius": r, "major_segments": M,
                                 "minor_segments": N})
    A = total_area(m)
    assert A == pytest.approx(torus_polyhedral_area(R, r, M, N), rel=1e-6)
    # Tessellation error bound.  With dphi = 2 pi / M, dpsi = 2 pi / N, chord c = 2 r sin(dpsi/2)
    # and sinc(x) = sin(x)/x, the trapezoid heights satisfy cos(dphi/2) c <= h_j <= c and the
    # parallel sides sum to 2 sin(dphi/2) (2R + 2 r cos(dpsi/2) cos(psi_mid)) > 0, whose cosines
    # sum to 0 over the ring.  Summing:
    #   cos(dphi/2) S <= A <= S,  S = 4 pi^2 R r sinc(dphi/2) sinc(dpsi/2),
    # so A -> 4 pi^2 R r with relative error O(dphi^2/6 + dpsi^2/24).
    dphi, dpsi = 2 * math.pi / M, 2 * math.pi / N
    sinc = lambda x: math.sin(x) / x  # noqa: E731
    S = 4 * math.pi ** 2 * R * r * sinc(dphi / 2) * sinc(dpsi / 2)
    assert math.cos(dphi / 2) * S * (1 - 1e-6) <= A <= S * (1 + 1e-6)
    exact = 4 * math.pi ** 2 * R * r
    assert abs(A - exact) / exact <= 1 - math.cos(dphi / 2) * sinc(dphi / 2) * sinc(dpsi / 2) \
        + 1e-6
    if M == 64:   # the default torus: the bound above is about 3.2e-3
        assert 1 - math.cos(dphi / 2) * sinc(dphi / 2) * sinc(dpsi / 2) < 3.3e-3


def test_torus_analytic_normals():
    R, r = 1.5, 0.4
    m = make_primitive("torus", {"major_radius": R, "minor_radius": r})
    p = m.positions.astype(np.float64)
    rho = np.hypot(p[:, 0], p[:, 2])
    centre = np.stack([p[:, 0] * R / rho, np.zeros(len(p)), p[:, 2] * R / rho], axis=1)
    np.testing.assert_allclose(np.linalg.norm(p - centre, axis=1), r, rtol=1e-5)
    np.testing.assert_allclose(m.normals, (p - centre) / r, atol=1e-5)


def test_defaults_match_primitive_docstring():
    assert len(make_primitive("sphere", {}).faces) == 2 * 64 * 31
    assert len(make_primitive("cylinder", {}).faces) == 2 * 64 + 2 * 64
    assert len(make_primitive("torus", {}).faces) == 2 * 64 * 32
    assert len(make_primitive("box", None).faces) == 12
    lo, hi = make_primitive("plane", {}).bounds()
    np.testing.assert_allclose(hi - lo, [2, 0, 2])


@settings(max_examples=30, deadline=None)
@given(kind=st.sampled_from(["sphere", "box", "cylinder", "torus"]),
       a=st.integers(3, 12), b=st.integers(2, 9), scale=st.floats(0.01, 100))
def test_random_primitives_closed_and_outward(kind, a, b, scale):
    params = {
        "sphere": {"radius": scale, "segments": a, "rings": b},
        "box": {"size": (scale, 2 * scale, 0.5 * scale), "divisions": (a - 2, b, 1)},
        "cylinder": {"radius": scale, "height": 2 * scale, "segments": a, "rings": b - 1},
        "torus": {"major_radius": scale, "minor_radius": 0.3 * scale, "major_segments": a,
                  "minor_segments": b + 1},
    }[kind]
    m = make_primitive(kind, params)
    assert_outward(m)
    assert_closed_consistent(m)
    assert signed_volume(m) > 0


# --------------------------------------------------------------------------------------------
# primitive parameter errors
# --------------------------------------------------------------------------------------------

def test_unknown_parameter_did_you_mean():
    with pytest.raises(InputError) as e:
        make_primitive("sphere", {"segmnts": 8}, source="scene.toml", field="objects[0].primitive")
    msg = str(e.value)
    assert msg.startswith("scene.toml: objects[0].primitive.segmnts: ")
    assert "did you mean 'segments'?" in msg
    assert e.value.field == "objects[0].primitive.segmnts"


def test_out_of_range_message_exact():
    with pytest.raises(InputError) as e:
        make_primitive("sphere", {"segments": 2}, field="objects[0].primitive")
    assert str(e.value) == "objects[0].primitive.segments: must be an integer in [3, 4096] (got 2)"


def test_unknown_kind():
    with pytest.raises(InputError) as e:
        make_primitive("sphre", {}, field="objects[3].primitive")
    assert "objects[3].primitive.kind" in str(e.value)
    assert "did you mean 'sphere'?" in str(e.value)


@pytest.mark.parametrize("kind,params,name,allowed", [
    ("sphere", {"radius": 0}, "radius", "> 0"),
    ("sphere", {"radius": -1}, "radius", "> 0"),
    ("sphere", {"radius": float("nan")}, "radius", "finite"),
    ("sphere", {"radius": float("inf")}, "radius", "finite"),
    ("sphere", {"radius": "1"}, "radius", "> 0"),
    ("sphere", {"radius": True}, "radius", "> 0"),
    ("sphere", {"rings": 1}, "rings", "[2, 4096]"),
    ("sphere", {"segments": 2.5}, "segments", "[3, 4096]"),
    ("sphere", {"segments": 5000}, "segments", "[3, 4096]"),
    ("sphere", {"segments": True}, "segments", "[3, 4096]"),
    ("plane", {"size": (1, 2, 3)}, "size", "2 such numbers"),
    ("plane", {"size": (1, 0)}, "size", "> 0"),
    ("plane", {"divisions": (0, 1)}, "divisions", "[1, 4096]"),
    ("box", {"size": (1, 1)}, "size", "3 such numbers"),
    ("box", {"divisions": 0}, "divisions", "[1, 4096]"),
    ("cylinder", {"height": 0}, "height", "> 0"),
    ("cylinder", {"rings": 0}, "rings", "[1, 4096]"),
    ("cylinder", {"caps": "yes"}, "caps", "true or false"),
    ("cylinder", {"caps": 1}, "caps", "true or false"),
    ("torus", {"minor_radius": 1.0}, "minor_radius", "< major_radius"),
    ("torus", {"major_radius": 0.2}, "minor_radius", "< major_radius"),
    ("torus", {"major_segments": 2}, "major_segments", "[3, 4096]"),
    ("torus", {"minor_segments": 2}, "minor_segments", "[3, 4096]"),
])
def test_bad_values_name_field_and_range(kind, params, name, allowed):
    with pytest.raises(InputError) as e:
        make_primitive(kind, params, source="s.toml", field="objects[1].primitive")
    msg = str(e.value)
    assert msg.startswith(f"s.toml: objects[1].primitive.{name}: ")
    assert allowed in msg
    assert "\n" not in msg


def test_parameter_of_another_kind_is_unknown():
    with pytest.raises(InputError, match=r"objects\[0\]\.primitive\.height: unknown parameter"):
        make_primitive("sphere", {"height": 2}, field="objects[0].primitive")


def test_params_must_be_dict():
    with pytest.raises(InputError, match="objects"):
        make_primitive("sphere", [1, 2], field="objects[0].primitive")


def test_triangle_cap():
    with pytest.raises(InputError) as e:
        make_primitive("sphere", {"segments": 4096, "rings": 4096}, field="objects[0].primitive")
    msg = str(e.value)
    assert msg.startswith("objects[0].primitive: ")
    assert str(MAX_TRIANGLES) in msg
    with pytest.raises(InputError, match="divisions"):
        make_primitive("plane", {"divisions": (4096, 4096)})


def test_integral_floats_accepted():
    m = make_primitive("sphere", {"segments": 8.0, "rings": 4.0})
    assert len(m.faces) == 2 * 8 * 3


# --------------------------------------------------------------------------------------------
# vertex normals: weightings computed by hand
# --------------------------------------------------------------------------------------------

# Vertex 0 at the origin is shared by
#   A: big triangle in z = 0:  normal +z, area 2,   angle at v0 = 90 deg
#   B: small triangle in x = 0: normal +x, area 1/2, angle at v0 = 90 deg
#   C: small triangle in y = 0: normal +y, area 1/2, angle at v0 = 45 deg
HAND_POS = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],      # A
                     [0, 1, 0], [0, 0, 1],                 # B uses 0, 3, 4
                     [1, 0, 1]], dtype=np.float64)         # C uses 0, 4, 5
HAND_FACES = np.array([[0, 1, 2], [0, 3, 4], [0, 4, 5]])


@pytest.mark.parametrize("weighting,expected,expected4", [
    # sum of unit normals (1, 1, 1)
    ("uniform", np.array([1, 1, 1]) / math.sqrt(3), np.array([1, 1, 0]) / math.sqrt(2)),
    # sum of cross products: 2*area * normal = (1, 1, 4)
    ("area", np.array([1, 1, 4]) / math.sqrt(18), np.array([1, 1, 0]) / math.sqrt(2)),
    # angle-weighted: pi/2 (+x) + pi/4 (+y) + pi/2 (+z) ~ (2, 1, 2)
    ("angle", np.array([2, 1, 2]) / 3.0, np.array([1, 2, 0]) / math.sqrt(5)),
])
def test_weightings_by_hand(weighting, expected, expected4):
    vn = vertex_normals(HAND_POS, HAND_FACES, weighting)
    assert vn.dtype == np.float64 and vn.shape == (6, 3)
    np.testing.assert_allclose(vn[0], expected, atol=1e-12)
    # vertex 4 = (0, 0, 1) is shared by B (+x, area 1/2, angle 45 deg there) and
    # C (+y, area 1/2, angle 90 deg there)
    np.testing.assert_allclose(vn[4], expected4, atol=1e-12)
    # vertices of a single face get that face's normal
    np.testing.assert_allclose(vn[1], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(vn[5], [0, 1, 0], atol=1e-12)
    # the same through prepare_mesh (no duplicated positions, so welding changes nothing)
    mesh = MeshData(HAND_POS, np.zeros((6, 3)), HAND_FACES, None, False)
    for weld in (True, False):
        prepared = prepare_mesh(mesh, weighting, weld=weld)
        assert prepared.normals.dtype == np.float32
        assert prepared.normals_from_file is False
        np.testing.assert_allclose(prepared.normals[0], expected, atol=1e-6)


def test_weightings_are_scale_and_rotation_equivariant():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    for w in ("uniform", "area", "angle"):
        a = vertex_normals(HAND_POS, HAND_FACES, w)
        b = vertex_normals(7.5 * HAND_POS @ q.T + [1, 2, 3], HAND_FACES, w)
        np.testing.assert_allclose(b, a @ q.T, atol=1e-12)


def test_zero_area_faces_isolated_and_cancelling_vertices():
    pos = np.vstack([HAND_POS, [[0.5, 0.5, 0.5], [9, 9, 9], [5, 5, 5]]])
    # a zero-area face touching vertex 0 (collinear 0, 6, 8: on the line x = y = z), and a
    # repeated-index face; vertex 7 is not used by any face
    faces = np.vstack([HAND_FACES, [[0, 6, 8], [1, 1, 2]]])
    for w in ("uniform", "area", "angle"):
        np.testing.assert_allclose(vertex_normals(pos, faces, w)[:6],
                                   vertex_normals(HAND_POS, HAND_FACES, w), atol=1e-12)
        vn = vertex_normals(pos, faces, w)
        np.testing.assert_array_equal(vn[6:], 0.0)   # only zero-area faces / unused
    # two coincident triangles of opposite winding cancel: zero normal
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    for w in ("uniform", "area", "angle"):
        np.testing.assert_array_equal(vertex_normals(tri, [[0, 1, 2], [0, 2, 1]], w), 0.0)
    # a face with a NaN corner contributes nothing
    bad = np.vstack([tri, [[np.nan, 0, 0]]])
    vn = vertex_normals(bad, [[0, 1, 2], [0, 1, 3]], "area")
    np.testing.assert_allclose(vn[:3], np.tile([0, 0, 1], (3, 1)))
    np.testing.assert_array_equal(vn[3], 0.0)


def test_unknown_weighting():
    with pytest.raises(InputError, match="did you mean 'angle'"):
        vertex_normals(HAND_POS, HAND_FACES, "angel")
    with pytest.raises(InputError) as e:
        prepare_mesh(make_primitive("box", {}), "smooth", source="a.toml",
                     field="objects[0].normals")
    assert str(e.value).startswith("a.toml: objects[0].normals: must be one of")


# --------------------------------------------------------------------------------------------
# prepare_mesh
# --------------------------------------------------------------------------------------------

def test_prepare_file_keeps_analytic_normals():
    box = make_primitive("box", {"divisions": 2})
    kept = prepare_mesh(box, "file")
    np.testing.assert_array_equal(kept.normals, box.normals)
    assert kept.normals_from_file and kept is not box and kept.normals is not box.normals


def test_prepare_file_without_file_normals_is_uniform():
    mesh = MeshData(HAND_POS, np.zeros((6, 3)), HAND_FACES, None, False)
    out = prepare_mesh(mesh, "file")
    np.testing.assert_allclose(out.normals[0], np.ones(3) / math.sqrt(3), atol=1e-6)


def test_angle_weighting_on_box_is_tessellation_independent():
    # each box corner sees a 90 degree corner of three sides however they are triangulated
    box = make_primitive("box", {"size": (1, 2, 3), "divisions": 3})
    out = prepare_mesh(box, "angle")
    p, n = box.positions.astype(np.float64), out.normals.astype(np.float64)
    half = np.array([0.5, 1, 1.5])
    on = np.isclose(np.abs(p), half, atol=1e-6)               # which bounding planes it is on
    expected = np.where(on, np.sign(p), 0.0)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(n, expected, atol=1e-6)
    # without welding the sides stay separate: the normals are the hard face normals
    np.testing.assert_allclose(prepare_mesh(box, "angle", weld=False).normals, box.normals,
                               atol=1e-6)


def test_recomputed_sphere_normals_are_smooth_across_seam_and_poles():
    sphere = make_primitive("sphere", {"segments": 32, "rings": 16})
    for w in ("uniform", "angle", "area"):
        out = prepare_mesh(sphere, w)
        assert_unit(out.normals)
        dots = np.einsum("ij,ij->i", out.normals.astype(np.float64),
                         sphere.normals.astype(np.float64))
        assert dots.min() > 0.995
        assert out.normals_from_file is False


# --------------------------------------------------------------------------------------------
# loading mesh files
# --------------------------------------------------------------------------------------------

TRI_OBJ_VN = """\
v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0
vn 0 0 2
vn 0.6 0 0.8
vn 0 0.6 0.8
vn 0 0 1
f 1//1 2//2 3//3
f 2//2 4//4 3//3
"""


def test_load_obj_with_vn_keeps_file_normals(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text(TRI_OBJ_VN)
    m = load_mesh(p)
    assert m.normals_from_file
    assert m.positions.dtype == np.float32 and m.faces.dtype == np.uint32
    assert len(m.faces) == 2
    # map by position: the non-geometric normals survive (normalised)
    want = {(0, 0, 0): (0, 0, 1), (1, 0, 0): (0.6, 0, 0.8), (0, 1, 0): (0, 0.6, 0.8),
            (1, 1, 0): (0, 0, 1)}
    for pos, nrm in zip(m.positions, m.normals):
        np.testing.assert_allclose(nrm, want[tuple(pos.tolist())], atol=1e-6)
    assert (np.einsum("ij,ij->i", face_normals(m), [[0, 0, 1]] * 2) > 0).all()
    assert_unit(m.normals)
    # "file" keeps them, "uniform" replaces them with the geometric +z
    np.testing.assert_array_equal(prepare_mesh(m, "file").normals, m.normals)
    np.testing.assert_allclose(prepare_mesh(m, "uniform").normals,
                               np.tile([0, 0, 1], (len(m.normals), 1)), atol=1e-6)


def test_load_obj_bad_file_normals_are_recomputed(tmp_path):
    p = tmp_path / "badn.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 1 0 0\nvn nan 0 0\nvn 0 0 0\n"
                 "f 1//1 2//2 3//3\n")
    m = load_mesh(p)
    assert m.normals_from_file
    by_pos = {tuple(q.tolist()): n for q, n in zip(m.positions, m.normals)}
    np.testing.assert_allclose(by_pos[(0, 0, 0)], [1, 0, 0])        # kept
    np.testing.assert_allclose(by_pos[(1, 0, 0)], [0, 0, 1])        # NaN -> recomputed
    np.testing.assert_allclose(by_pos[(0, 1, 0)], [0, 0, 1])        # zero -> recomputed


def test_load_obj_without_vn_and_uvs(tmp_path):
    box = trimesh.creation.box(extents=(1, 2, 3))
    p = tmp_path / "box.obj"
    box.export(p)
    assert "vn " not in p.read_text()
    m = load_mesh(p)
    assert m.normals_from_file is False
    assert len(m.faces) == 12 and len(m.positions) == 8
    assert total_area(m) == pytest.approx(2 * (2 + 6 + 3), rel=1e-6)
    assert signed_volume(m) == pytest.approx(6, rel=1e-6)
    assert_unit(m.normals)
    # uniform normals of a welded box corner point outwards
    assert (np.einsum("ij,ij->i", m.normals, m.positions) > 0).all()
    assert m.uvs is None

    q = tmp_path / "uv.obj"
    q.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    m = load_mesh(q)
    assert m.uvs is not None and m.uvs.shape == (3, 2)
    for pos, uv in zip(m.positions, m.uvs):
        np.testing.assert_allclose(uv, pos[:2])


def test_load_ply_with_and_without_normals(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.5)
    normals = np.asarray(sphere.vertex_normals).copy()        # puts them in the cache: exported
    p = tmp_path / "s.ply"
    sphere.export(p)
    m = load_mesh(p)
    assert m.normals_from_file
    np.testing.assert_allclose(m.positions, sphere.vertices, atol=1e-6)
    np.testing.assert_array_equal(m.faces, sphere.faces)
    np.testing.assert_allclose(m.normals, normals, atol=1e-6)

    q = tmp_path / "plain.ply"
    q.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                 "end_header\n0 0 0\n0 1 0\n0 0 1\n3 0 1 2\n")
    m = load_mesh(q)
    assert not m.normals_from_file
    np.testing.assert_allclose(m.normals, np.tile([1, 0, 0], (3, 1)), atol=1e-6)


def test_load_stl(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=1)
    p = tmp_path / "s.stl"
    sphere.export(p)
    m = load_mesh(p)
    assert not m.normals_from_file
    assert len(m.faces) == len(sphere.faces) and len(m.positions) == 3 * len(sphere.faces)
    fn = face_normals(m)
    assert (np.einsum("ij,ij->i", fn, m.positions[m.faces[:, 0]]) > 0).all()
    # unwelded (weld=False) uniform normals of an STL are its face normals
    flat = prepare_mesh(m, "uniform", weld=False)
    for k in range(3):
        np.testing.assert_allclose(flat.normals[m.faces[:, k]], fn, atol=1e-6)
    # welded: smooth, close to the sphere's radial direction
    smooth = prepare_mesh(m, "uniform").normals.astype(np.float64)
    radial = m.positions / np.linalg.norm(m.positions, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", smooth, radial).min() > 0.98


def test_load_off(tmp_path):
    box = trimesh.creation.box()
    p = tmp_path / "b.off"
    box.export(p)
    m = load_mesh(p)
    assert len(m.faces) == 12 and not m.normals_from_file
    assert signed_volume(m) == pytest.approx(1.0, rel=1e-6)


def test_load_glb_scene_flattens_with_transforms(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    _ = sphere.vertex_normals                                  # export NORMAL
    scene = trimesh.Scene()
    scene.add_geometry(sphere, node_name="a", geom_name="s",
                       transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    mirror = np.diag([-1.0, 2.0, 1.0, 1.0])                   # mirroring, non-uniform
    mirror[:3, 3] = [-3, 0, 0]
    scene.add_geometry(sphere, node_name="b", geom_name="s", transform=mirror)
    p = tmp_path / "two.glb"
    scene.export(p)
    m = load_mesh(p)
    assert m.normals_from_file
    assert len(m.faces) == 2 * len(sphere.faces)
    lo, hi = m.bounds()
    np.testing.assert_allclose(lo, [-4, -2, -1], atol=1e-5)
    np.testing.assert_allclose(hi, [4, 2, 1], atol=1e-5)
    # every face still points away from its own centre (winding fixed for the mirror)
    centre = np.where(m.positions[m.faces[:, 0], 0:1] > 0, [[3, 0, 0]], [[-3, 0, 0]])
    fc = m.positions.astype(np.float64)[m.faces.astype(np.intp)].mean(axis=1)
    assert (np.einsum("ij,ij->i", face_normals(m), fc - centre) > 0).all()
    # normals went through the inverse transpose: they match the ellipsoid's outward normal
    left = m.positions[:, 0] < 0
    d = (m.positions[left].astype(np.float64) - [-3, 0, 0]) / [1, 4, 1]   # grad of x^2+y^2/4+z^2
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(m.normals[left], d, atol=1e-5)
    assert_unit(m.normals)


def test_load_glb_without_normals(tmp_path):
    p = tmp_path / "b.glb"
    trimesh.creation.box().export(p)
    m = load_mesh(p)
    assert not m.normals_from_file and len(m.faces) == 12


# --------------------------------------------------------------------------------------------
# loading errors
# --------------------------------------------------------------------------------------------

def load_error(path) -> str:
    with pytest.raises(InputError) as e:
        load_mesh(path, source="scene.toml", field="objects[2].mesh")
    msg = str(e.value)
    assert msg.startswith("scene.toml: objects[2].mesh: "), msg
    assert "\n" not in msg
    return msg


def test_missing_file(tmp_path):
    p = tmp_path / "nope.obj"
    assert load_error(p) == f"scene.toml: objects[2].mesh: mesh file not found: {p}"


def test_directory_and_unsupported_format(tmp_path):
    assert "not a file" in load_error(tmp_path)
    p = tmp_path / "m.foo"
    p.write_text("hello")
    assert "unsupported mesh format '.foo'" in load_error(p)


@pytest.mark.parametrize("name,text,fragment", [
    ("empty.obj", "", "no triangles"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles"),
    ("garbage.obj", "hello world\n", "no triangles"),
    ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    ("inf.obj", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    ("huge.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    ("oob.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "line 4: face vertex index 7 is out of range"),
    ("oob.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n", ""),
    ("oob.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "out of range"),
    ("garbage.stl", "garbage", ""),
    ("garbage.glb", "not a glb file at all", "cannot read"),
])
def test_bad_files(tmp_path, name, text, fragment):
    p = tmp_path / name
    p.write_text(text)
    msg = load_error(p)
    assert fragment in msg


def test_meshdata_validates_shapes():
    with pytest.raises(ValueError):
        MeshData(np.zeros((3, 3)), np.zeros((2, 3)), [[0, 1, 2]], None, False)
    with pytest.raises(ValueError):
        MeshData(np.zeros((3, 3)), np.zeros((3, 3)), [[0, 1, 3]], None, False)
    with pytest.raises(ValueError):
        MeshData(np.zeros((3, 3)), np.zeros((3, 3)), [[0, 1, 2]], np.zeros((3, 3)), False)


@pytest.mark.parametrize("primitives", [1, 2])
def test_whole_file_gltf_uvs_are_the_files(tmp_path, primitives):
    """trimesh's glTF reader turns v up (1 - v); the whole-file mesh keeps glTF's v (down the image,
    as textures.wgsl reads it), as ``part`` does: the same uvs both ways, the file's to float32."""
    from wgpu_illum.testing.gltf_files import GltfBuilder, quad
    b = GltfBuilder()
    mat = b.material(pbrMetallicRoughness={"baseColorFactor": [1, 1, 1, 1]})   # trimesh keeps uvs with one
    p, n, _, f = quad()
    uv = np.array([[0.1, 0.2], [0.9, 0.3], [0.7, 0.95], [0.05, 0.6]])
    b.node(mesh=b.mesh(*[b.primitive(p + [0, k, 0], n, uv, faces=f, material=mat) for k in range(primitives)]))
    path = b.write(tmp_path / "q.glb")
    whole = load_mesh(path)
    parts = np.concatenate([load_mesh(path, part=(0, k)).uvs for k in range(primitives)])
    np.testing.assert_allclose(parts, np.tile(uv, (primitives, 1)), atol=1e-7)
    np.testing.assert_allclose(whole.uvs, parts, atol=1e-7)
