"""Enumerations that Python and WGSL share: the one place their names and values are written.

The WGSL side reads them as generated constants (see gpu/shaders.py); the float64 twin and the
plan import them from here.
"""

from __future__ import annotations

# texture wrap modes (wgsl/textures.wgsl WRAP_*)
WRAP_MODES = {"repeat": 0, "clamp": 1, "mirror": 2}
# intermediate surfaces of two-part (S, O) texture mapping (wgsl/uvmap.wgsl SURFACE_*)
SURFACES = {"plane": 0, "cylinder": 1, "sphere": 2, "box": 3}
# O-mappings: which ray meets the intermediate surface (wgsl/uvmap.wgsl OMAP_*)
OMAPS = {"object_normal": 0, "surface_normal": 1, "centroid": 2}
# how an environment sample combines with the local model (wgsl/cubemap.wgsl ENV_*)
ENV_COMBINES = {"multiply": 0, "mix": 1, "add": 2}
# colour spaces of image inputs: "auto" decides from the file (8/16-bit integer formats and sRGB
# metadata: sRGB; EXR, HDR, PFM: linear)
COLORSPACES = ("auto", "srgb", "linear")
# how vertex normals are made: read from the file, or recomputed with one of the face weightings
WEIGHTINGS = ("uniform", "angle", "area")
NORMAL_MODES = ("file",) + WEIGHTINGS
