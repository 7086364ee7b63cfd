"""The gathering directions (radiosity/gather.py sobol_directions): a texel's rays over all its
passes are one (0, m, 2)-net of Sobol's 2D sequence, Cranley-Patterson rotated per texel, mapped
to the cosine-weighted hemisphere."""

import numpy as np

from wgpu_illum.radiosity.gather import PASS_RAYS, sobol2, sobol_directions
from wgpu_illum.radiosity.texels import frames


def test_sobol_prefixes_are_nets():
    u = sobol2(np.arange(256))
    for m in (4, 6, 8):                                   # 16, 64, 256 rays: 1, 4, 16 passes
        for a in range(m + 1):
            cells = np.floor(u[:2 ** m, 0] * 2 ** a) * 2 ** (m - a) + np.floor(u[:2 ** m, 1] * 2 ** (m - a))
            assert len(np.unique(cells)) == 2 ** m          # one point per elementary interval


def test_directions_are_the_rotated_net_on_the_cosine_hemisphere():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(5, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[1] = n[0]                                             # two texels facing the same way
    shift = rng.random((5, 2))
    d = np.concatenate([sobol_directions(n, p * PASS_RAYS, PASS_RAYS, shift) for p in range(4)], 1)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1, atol=1e-12)
    z = np.einsum("mkc,mc->mk", d, n)
    assert (z >= 0).all()
    # back to the unit square: u2 = 1 - z^2 (sin^2 theta), u1 = phi / 2 pi; minus the shift, a net
    t, b = frames(n)
    phi = np.arctan2(np.einsum("mkc,mc->mk", d, b), np.einsum("mkc,mc->mk", d, t)) / (2 * np.pi) % 1.0
    u = np.stack([phi, 1 - z ** 2], -1)
    back = (u - shift[:, None, :]) % 1.0
    np.testing.assert_allclose(np.sort(back[0, :, 0]), np.sort(sobol2(np.arange(64))[:, 0]), atol=1e-9)
    assert np.abs(d[0] - d[1]).max() > 0.1                  # ... do not share their rays (own rotation)
