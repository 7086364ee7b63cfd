"""The maps of one planned object, as the renderer uploads them and the reference reads them.

Each is built from the scene's description (``scene.model.Texture``, ``EnvMap``, ``BumpMap``,
``Displacement``, ``LightMap``, ``EmissionMap``) once its images are loaded; ``key`` names the loaded image (file,
mtime, colour space) so that the GPU textures and the reference's mip chains are made once per
image, not once per object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class TexturePlan:
    """A base-colour map."""

    key: tuple                  # the image's AssetCache key
    image: object               # images.read.Texels as stored (codes and their table, or floats)
    filter: str                 # "nearest" | "linear" | "trilinear"
    modulate: str               # "kd" | "kd+ka": which material terms the texel multiplies
    uv: str                     # "mesh" (the mesh's uvs) | "intermediate" (a generated mapping)
    wrap: tuple[int, int]       # (u, v) address modes, core.enums.WRAP_MODES values


@dataclass
class EnvPlan:
    """A cube environment map: six faces, or an equirectangular image converted on the GPU."""

    key: tuple                  # names the faces (or the equirectangular image) and colour space
    faces: np.ndarray | None    # (6, n, n, 4) float32 +X, -X, +Y, -Y, +Z, -Z; None for equirect
    equirect: np.ndarray | None # (h, w, 4) float32 when converted on the GPU, else None
    size: int                   # the cube's side in texels for a converted equirect image


@dataclass
class BumpPlan:
    """A bump (height) or tangent-space normal map."""

    key: tuple                  # the image's AssetCache key
    image: object               # images.read.Texels: float32, the file's channels
    kind: str                   # "height" | "normal"


@dataclass
class DisplacementPlan:
    """A displacement map, applied on the GPU by subdividing every triangle into 4^level."""

    key: tuple                  # the image's AssetCache key
    image: object               # images.read.Texels: float32, the file's channels; the first is the height
    scale: float                # object-space displacement per unit height
    level: int                  # subdivision level (the adaptive choice, where asked for)


@dataclass
class EmissionMapPlan:
    """An emission map on the mesh's uvs: the material's emission times its texel."""

    key: tuple                  # the image's AssetCache key
    image: np.ndarray           # (h, w, 4) float32 linear RGBA
    wrap: tuple[int, int]       # (u, v) address modes, core.enums.WRAP_MODES values


@dataclass
class LightMapPlan:
    """A light map on the mesh's second uv set."""

    key: tuple                  # the image's key + (the light-map mesh's key, the margin)
    image: object               # images.read.Texels: float32, the file's channels, dilated around the uv2 charts
    mode: str                   # "multiply" | "add"
