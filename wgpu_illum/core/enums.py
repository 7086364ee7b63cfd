"""Enumerations that Python and WGSL share: the one place their names and values are written.

Each table maps a scene-file name to the u32 the GPU records carry.  The WGSL side reads them as
generated constants (``constants.wgsl``, made by :func:`wgpu_illum.core.constants.wgsl_constants`
with the prefixes of :data:`WGSL_ENUMS`: ``WRAP_REPEAT``, ``SURFACE_PLANE``, ``LIGHT_SPOT`` ...);
the float64 twin, the plan and the GPU code import them from here.
"""

from __future__ import annotations

# light kinds (Light.kind)
LIGHT_KINDS = {"point": 0, "directional": 1, "spot": 2}
# specular models (Material.specular_model)
SPECULAR_MODELS = {"phong": 0, "blinn": 1}
# where the viewer is (Frame.viewer): V towards the eye, or the constant +z
VIEWER_MODES = {"local": 0, "infinite": 1}
# texture wrap modes (Object.tex_wrap_u/v)
WRAP_MODES = {"repeat": 0, "clamp": 1, "mirror": 2}
# texture filters of the conformance entry point cs_sample_texture (its FILTER override)
FILTERS = {"nearest": 0, "bilinear": 1, "trilinear": 2}
# intermediate surfaces of two-part (S, O) texture mapping (UvMapping.surface)
SURFACES = {"plane": 0, "cylinder": 1, "sphere": 2, "box": 3}
# O-mappings: which ray meets the intermediate surface (UvMapping.omap)
OMAPS = {"object_normal": 0, "surface_normal": 1, "centroid": 2}
# how an environment sample combines with the local model (Object.env_combine)
ENV_COMBINES = {"multiply": 0, "mix": 1, "add": 2}
# how a light map combines with the shaded colour (Object.lightmap_mode)
LIGHTMAP_MODES = {"multiply": 0, "add": 1}

# WGSL const prefix of each table: entry NAME of table T becomes `const PREFIX_NAME: u32`
WGSL_ENUMS = (("LIGHT", LIGHT_KINDS), ("SPECULAR", SPECULAR_MODELS), ("VIEWER", VIEWER_MODES),
              ("WRAP", WRAP_MODES), ("FILTER", FILTERS), ("SURFACE", SURFACES), ("OMAP", OMAPS),
              ("ENV", ENV_COMBINES), ("LIGHTMAP", LIGHTMAP_MODES))

LIGHT_POINT = LIGHT_KINDS["point"]
LIGHT_DIRECTIONAL = LIGHT_KINDS["directional"]
LIGHT_SPOT = LIGHT_KINDS["spot"]
SPECULAR_PHONG = SPECULAR_MODELS["phong"]
SPECULAR_BLINN = SPECULAR_MODELS["blinn"]
VIEWER_LOCAL = VIEWER_MODES["local"]
VIEWER_INFINITE = VIEWER_MODES["infinite"]

# colour spaces of image inputs: "auto" decides from the file (8/16-bit integer formats and sRGB
# metadata: sRGB; EXR, HDR, PFM: linear)
COLORSPACES = ("auto", "srgb", "linear")
# how vertex normals are made: read from the file, or recomputed with one of the face weightings
WEIGHTINGS = ("uniform", "angle", "area")
NORMAL_MODES = ("file",) + WEIGHTINGS
