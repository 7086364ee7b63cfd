"""glTF's lights, materials and textures as the note's model: the conversions of docs/gltf.md, one
function each, and the warning lines for what is not used.

Lights (``KHR_lights_punctual``): glTF's radiometric units give a Lambertian surface of albedo c
the radiance L = (c / pi) E (N.L), E = I / d^2 (point, spot: I in candela) or E = I (directional:
lux).  Our model gives k_d I_l f_rad (N.L), so with k_d = c the light's intensity is I / pi and
f_rad = 1 / d^2: ``attenuation = [0, 0, 1]`` (under the shaders' denominator floor).  Spot cones:
glTF's falloff is t^2 with t = clamp((cos a - cos outer) / (cos inner - cos outer), 0, 1) (the
spec's sample code); ours is (cos a)^e inside ``cutoff``: cutoff = outer, and e is fitted by least
squares to t^2 over a in [0, outer] (:func:`fit_spot_exponent`, its largest error reported).

Materials (``pbrMetallicRoughness``, base colour c, metallic m, roughness r): k_d = c (1 - m),
k_a = k_d, F0 = 0.04 (1 - m) + c m (``KHR_materials_specular``: 0.04 becomes min(0.04
specularColorFactor, 1) specularFactor), alpha = r^2, n_s = 2 / alpha^2 - 2 in [0, 10000] (the
Blinn-Phong exponent whose normalised lobe (n + 2) / 2pi has GGX's peak 1 / (pi alpha^2)), and
k_s = F0 (n_s + 2) / 8 (that normalisation with the microfacet model's 1/4 at N.V = 1, the lights'
1/pi already in I_l); emission = emissiveFactor x emissive_strength.
"""

from __future__ import annotations

import math
import os
from urllib.parse import unquote

from wgpu_illum.scene.declaration import MAX_COORDINATE, MAX_SHININESS, MAX_SPOT_EXPONENT
from wgpu_illum.scene.model import (BumpMap, DirectionalLight, EmissionMap, Material, PointLight, SpotLight,
                                    Texture)

#: What is read of each kind of glTF object ("name" and "extras" are never warned about).
USED = {
    "material": {"pbrMetallicRoughness", "normalTexture", "emissiveFactor", "emissiveTexture", "alphaMode",
                 "doubleSided", "extensions"},
    "pbr": {"baseColorFactor", "baseColorTexture", "metallicFactor", "roughnessFactor"},
    "material_ext": {"KHR_materials_emissive_strength", "KHR_materials_specular"},
    "specular": {"specularFactor", "specularColorFactor"},
    "texture_info": {"index", "texCoord", "scale", "extensions"},
    "transform": {"offset", "rotation", "scale"},
    "light": {"type", "color", "intensity", "spot"},
    "spot": {"innerConeAngle", "outerConeAngle"},
}
_FILTERS = {9728: "nearest", 9729: "linear"}           # magFilter / minFilter without mipmaps
_WRAPS = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
_EXT_UNKNOWN = ("material", "extension")


class Notes:
    """The warning lines of one import: one line per property not used (indices folded into
    ``[*]``, with how many times it occurred)."""

    def __init__(self, shown: str):
        self.shown, self.counts, self.infos = shown, {}, []

    def info(self, where: str, text: str):
        """A line that reports a conversion (not folded)."""
        self.infos.append(f"glTF {self.shown}: {where}: {text}")

    def unused(self, where: str, why: str = "not used"):
        key = (_fold(where), why)
        self.counts[key] = self.counts.get(key, 0) + 1

    def unknown_keys(self, d: dict, used: set, where: str):
        for k in d:
            if k not in used and k not in ("name", "extras"):
                self.unused(f"{where}.{k}")

    def lines(self) -> list[str]:
        out = []
        for (where, why), n in self.counts.items():
            times = f" ({n} times)" if n > 1 else ""
            out.append(f"glTF {self.shown}: {where}: {why}{times}")
        return out + self.infos


def _fold(where: str) -> str:
    import re
    return re.sub(r"\[\d+\]", "[*]", where)


def ours(d: dict) -> dict | None:
    """The ``extras.wgpu_illum`` table of a glTF object (what ``wgpu-illum export`` keeps), or None."""
    extras = d.get("extras") if isinstance(d, dict) else None
    value = extras.get("wgpu_illum") if isinstance(extras, dict) else None
    return value if isinstance(value, dict) else None


def _read_back(key: str, value: dict, where: str):
    """A light or material from the scene-file layout kept in extras (read as a scene would be)."""
    from wgpu_illum.scene.read import scene_from_dict
    try:
        s = scene_from_dict({key: [value] if key == "lights" else {"x": value}}, source=f"extras of {where}",
                            validate=True)
    except ValueError as e:
        raise ValueError(f"{where}.extras.wgpu_illum: {e}") from None
    return s.lights[0] if key == "lights" else s.materials["x"]


# ------------------------------------------------------------------------------------------------
# Lights
# ------------------------------------------------------------------------------------------------

def spot_falloff(cos_a, cos_inner: float, cos_outer: float):
    """glTF's spot falloff t^2, t = clamp((cos a - cos outer) / (cos inner - cos outer), 0, 1)."""
    import numpy as np
    t = np.clip((np.asarray(cos_a) - cos_outer) / max(cos_inner - cos_outer, 1e-3), 0.0, 1.0)
    return t * t


def fit_spot_exponent(inner: float, outer: float) -> tuple[float, float]:
    """(e, the largest |(cos a)^e - t^2| over a in [0, outer]) for glTF cone angles in radians:
    the least-squares e on 512 angles, searched on a log grid then refined (golden section)."""
    import numpy as np
    a = np.linspace(0.0, outer, 512)
    c = np.cos(a)
    target = spot_falloff(c, math.cos(inner), math.cos(outer))

    def sse(e):
        return float(((c ** e - target) ** 2).sum())
    grid = np.concatenate([[0.0], np.geomspace(1e-2, MAX_SPOT_EXPONENT, 200)])
    k = int(np.argmin([sse(e) for e in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if sse(x1) < sse(x2):
            hi = x2
        else:
            lo = x1
    e = (lo + hi) / 2
    return float(e), float(np.abs(c ** e - target).max())


def convert_light(ld: dict, where: str, position, direction, notes: Notes):
    """A ``KHR_lights_punctual`` light (its JSON) placed at ``position`` pointing along
    ``direction`` (the node's -Z) as a PointLight / SpotLight / DirectionalLight (see the module's
    text); None for an unknown type (warned)."""
    kept = ours(ld)
    if kept is not None:                     # written by wgpu-illum export: the original light, placed here
        light = _read_back("lights", {k: v for k, v in kept.items() if k not in ("position", "direction")}, where)
        if hasattr(light, "position"):
            light.position = position
        if hasattr(light, "direction"):
            light.direction = direction
        return light
    notes.unknown_keys(ld, USED["light"] | {"range"}, where)
    kind = ld.get("type")
    color, intensity, rng = _light_values(ld, kind, where, notes)
    if kind == "directional":
        return DirectionalLight(color=color, intensity=intensity, direction=direction)
    if kind == "point":
        return PointLight(color=color, intensity=intensity, attenuation=(0.0, 0.0, 1.0), position=position,
                          range=rng)
    if kind == "spot":
        inner, outer = _cone(ld, where, notes)
        exponent, err = fit_spot_exponent(inner, outer)
        notes.info(f"{where}.spot", f"cone inner {math.degrees(inner):.4g} / outer {math.degrees(outer):.4g} "
                     f"degrees drawn as cutoff {math.degrees(outer):.4g} with exponent {exponent:.4g} (largest "
                     f"error of the fit {err:.3f})")
        return SpotLight(color=color, intensity=intensity, attenuation=(0.0, 0.0, 1.0), position=position,
                         direction=direction, cutoff=min(math.degrees(outer), 90.0), exponent=exponent, range=rng)
    notes.unused(f"{where}.type", f"light type {kind!r} not used")
    return None


def number(d: dict, key: str):
    """``d[key]`` as a float when it is a finite real number (not a bool), else None."""
    v = d.get(key)
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return float(v)
    return None


def _light_values(ld: dict, kind, where: str, notes: Notes):
    """(color, intensity / pi, range or None) of a light.  A color or intensity that is not of the
    schema's shape (3 numbers, a number) is malformed (ValueError: one error line); a value of the
    right shape outside the schema's range is one warning line saying what is drawn instead (the
    glTF Validator's rules: color in [0, 1], intensity >= 0, range > 0 and only on point and spot
    lights, ``spot`` only on spot lights)."""
    color = ld.get("color", [1.0, 1.0, 1.0])
    ok = isinstance(color, list) and len(color) == 3 and all(
        isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in color)
    if not ok:                                                  # not the schema's shape: malformed
        raise ValueError(f"{where}.color: must be 3 numbers in [0, 1] (got {color!r})")
    if not all(0.0 <= c <= 1.0 for c in color):
        notes.unused(f"{where}.color", f"{color!r} outside [0, 1]: drawn clamped to it")
    color = tuple(min(max(float(c), 0.0), 1.0) for c in color)
    intensity = number(ld, "intensity") if "intensity" in ld else 1.0
    if intensity is None:
        raise ValueError(f"{where}.intensity: must be a number >= 0 (got {ld['intensity']!r})")
    if intensity < 0 or intensity > MAX_COORDINATE:
        notes.unused(f"{where}.intensity", f"{ld['intensity']!r} not used: glTF's intensity is a number >= 0: "
                     "drawn with the default 1")
        intensity = 1.0
    rng = number(ld, "range")
    rng = rng if rng is not None and 0 < rng <= MAX_COORDINATE else None
    if "range" in ld and kind == "directional":
        notes.unused(f"{where}.range", "not used: a directional light has no range")
    elif "range" in ld and rng is None:
        notes.unused(f"{where}.range", f"{ld['range']!r} not used: glTF's range is a number > 0")
    if "spot" in ld and kind in ("point", "directional"):
        notes.unused(f"{where}.spot", f"not used: a {kind} light has no cone")
    return color, intensity / math.pi, rng


def _cone(ld: dict, where: str, notes: Notes) -> tuple[float, float]:
    """A spot light's (inner, outer) cone angles in radians: the spec's defaults (0, pi/4) where
    absent; an outer angle outside (0, pi/2] is one warning line and drawn as pi/4 (<= 0) or pi/2,
    an inner one outside [0, outer) one line and drawn as 0 (the spec's choice for engines with one
    angle)."""
    spot = ld.get("spot")
    if not isinstance(spot, dict):
        notes.unused(f"{where}.spot", "missing (a spot light needs it): drawn with the defaults inner 0, "
                     "outer pi/4")
        spot = {}
    notes.unknown_keys(spot, USED["spot"], f"{where}.spot")
    outer = number(spot, "outerConeAngle") if "outerConeAngle" in spot else math.pi / 4
    if outer is None or not 0 < outer <= math.pi / 2:
        drawn = math.pi / 2 if outer is not None and outer > math.pi / 2 else math.pi / 4
        notes.unused(f"{where}.spot.outerConeAngle", f"{spot['outerConeAngle']!r} outside (0, pi/2]: drawn as "
                     f"{drawn:.6g}")
        outer = drawn
    inner = number(spot, "innerConeAngle") if "innerConeAngle" in spot else 0.0
    if inner is None or not 0 <= inner < outer:
        notes.unused(f"{where}.spot.innerConeAngle", f"{spot['innerConeAngle']!r} outside [0, outerConeAngle "
                     f"{outer:.6g}): drawn as 0")
        inner = 0.0
    return inner, outer


# ------------------------------------------------------------------------------------------------
# Materials
# ------------------------------------------------------------------------------------------------

def pbr_to_phong(base, metallic: float, roughness: float, spec_factor: float = 1.0,
                 spec_color=(1.0, 1.0, 1.0)) -> dict:
    """k_a, k_d, k_s, n_s of a metallic-roughness material (see the module's text)."""
    c = [float(x) for x in base[:3]]
    m = min(max(float(metallic), 0.0), 1.0)
    r = min(max(float(roughness), 0.0), 1.0)
    alpha = r * r
    n_s = MAX_SHININESS if alpha == 0 else min(max(2.0 / (alpha * alpha) - 2.0, 0.0), MAX_SHININESS)
    f0 = [min(0.04 * sc, 1.0) * spec_factor * (1 - m) + ci * m for ci, sc in zip(c, spec_color)]
    k_d = tuple(ci * (1 - m) for ci in c)
    return {"k_a": k_d, "k_d": k_d, "k_s": tuple(f * (n_s + 2.0) / 8.0 for f in f0), "n_s": n_s}


def convert_material(md: dict, where: str, images: "Images", notes: Notes) -> Material:
    """A glTF material (its JSON) as a Material: the conversion above, the base-colour texture
    with its sampler, the normal map; what else it holds is warned about."""
    notes.unknown_keys(md, USED["material"], where)
    pbr = md.get("pbrMetallicRoughness") or {}
    notes.unknown_keys(pbr, USED["pbr"], f"{where}.pbrMetallicRoughness")
    ext = md.get("extensions") or {}
    notes.unknown_keys(ext, USED["material_ext"], f"{where}.extensions")
    spec = ext.get("KHR_materials_specular") or {}
    notes.unknown_keys(spec, USED["specular"], f"{where}.extensions.KHR_materials_specular")
    base = list(pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0)))
    values = pbr_to_phong(base, pbr.get("metallicFactor", 1.0), pbr.get("roughnessFactor", 1.0),
                          float(spec.get("specularFactor", 1.0)), spec.get("specularColorFactor", (1.0, 1.0, 1.0)))
    strength = float((ext.get("KHR_materials_emissive_strength") or {}).get("emissiveStrength", 1.0))
    emission = tuple(float(x) * strength for x in md.get("emissiveFactor", (0.0, 0.0, 0.0)))
    mode = md.get("alphaMode", "OPAQUE")
    if mode != "OPAQUE":
        notes.unused(f"{where}.alphaMode", f"{mode} not used: drawn OPAQUE (alpha {base[3] if len(base) > 3 else 1})")
    mat = Material(emission=emission, specular_model="blinn", **values)
    kept = ours(md)
    if kept is not None:                     # written by wgpu-illum export: the original values
        orig = _read_back("materials", {k: v for k, v in kept.items() if k not in ("texture", "env", "bump",
                                                                                   "lightmap", "emission_map")}, where)
        mat = Material(k_a=orig.k_a, k_d=orig.k_d, k_s=orig.k_s, n_s=orig.n_s, emission=orig.emission,
                       specular_model=orig.specular_model)
    if "baseColorTexture" in pbr:
        mat.texture = images.texture(pbr["baseColorTexture"], f"{where}.pbrMetallicRoughness.baseColorTexture")
    if "normalTexture" in md:
        info = md["normalTexture"]
        path = images.path_of(info, f"{where}.normalTexture")
        if path is not None:
            mat.bump = BumpMap(path=path, kind="normal", scale=float(info.get("scale", 1.0)), colorspace="linear")
    if "emissiveTexture" in md:
        info = md["emissiveTexture"]
        path = images.path_of(info, f"{where}.emissiveTexture")
        if path is not None:      # emission = emissiveFactor x strength x the texel (sRGB, as glTF's)
            mat.emission_map = EmissionMap(path=path, colorspace="srgb", wrap=images.sampler(info)[1])
    return mat


class Images:
    """The file paths of a document's images (relative to the scene folder, as Texture paths are;
    an embedded image as ``FILE.glb#images/N``, which the plan's AssetCache reads out of the file)
    and the Texture of a texture reference (its sampler's filter and wraps)."""

    def __init__(self, js: dict, rel: str, notes: Notes):
        self.js, self.rel, self.notes = js, rel, notes
        self.folder = os.path.dirname(rel)

    def path_of(self, info: dict, where: str) -> str | None:
        """The image path a textureInfo names, or None (warned: embedded, a URL, texCoord 1, a
        texture transform)."""
        self.notes.unknown_keys(info, USED["texture_info"], where)
        for name in info.get("extensions") or {}:
            if name != "KHR_texture_transform" or not where.endswith("baseColorTexture"):
                self.notes.unused(f"{where}.extensions.{name}")
        if info.get("texCoord", 0) != 0:
            self.notes.unused(f"{where}.texCoord", f"texCoord {info.get('texCoord')} not used: textures read TEXCOORD_0")
            return None
        try:
            tex = self.js["textures"][info["index"]]
            img_i = tex["source"]
            img = self.js["images"][img_i]
        except (KeyError, IndexError, TypeError):
            self.notes.unused(f"{where}.index", "names no image: texture not used")
            return None
        for k in tex:
            if k not in ("source", "sampler", "name", "extras"):
                self.notes.unused(f"textures[{info['index']}].{k}")
        uri = img.get("uri")
        if not isinstance(uri, str) or uri.startswith("data:"):     # in a bufferView or a data: URI
            return f"{self.rel}#images/{img_i}"
        if ":" in uri.split("/", 1)[0]:
            self.notes.unused(f"images[{img_i}].uri", "not a relative file path: not used")
            return None
        return os.path.join(self.folder, unquote(uri)) if self.folder else unquote(uri)

    def sampler(self, info: dict) -> tuple[str, list[str]]:
        """(filter, [wrap u, wrap v]) of a textureInfo's sampler (glTF's defaults without one:
        mipmapped, REPEAT)."""
        tex = self.js["textures"][info["index"]]
        try:
            s = self.js["samplers"][tex["sampler"]] if "sampler" in tex else {}
        except (KeyError, IndexError, TypeError):
            s = {}
        mn = s.get("minFilter")
        filt = _FILTERS.get(mn, "trilinear") if mn is not None else _FILTERS.get(s.get("magFilter"), "trilinear")
        return filt, [_WRAPS.get(s.get("wrapS", 10497), "repeat"), _WRAPS.get(s.get("wrapT", 10497), "repeat")]

    def texture(self, info: dict, where: str) -> Texture | None:
        path = self.path_of(info, where)
        if path is None:
            return None
        t = Texture(path=path, colorspace="srgb", modulate="kd+ka", mapping="mesh")
        t.filter, t.wrap = self.sampler(info)
        tt = (info.get("extensions") or {}).get("KHR_texture_transform")
        if isinstance(tt, dict):
            self.notes.unknown_keys(tt, USED["transform"], f"{where}.extensions.KHR_texture_transform")
            t.uv_transform = texture_transform(tt.get("offset", (0.0, 0.0)), float(tt.get("rotation", 0.0)),
                                               tt.get("scale", (1.0, 1.0)))
        return t


def texture_transform(offset, rotation: float, scale) -> tuple:
    """``KHR_texture_transform`` as our Texture.uv_transform [a, b, c, d, e, f]: the extension's
    M = T(offset) R(rotation) S(scale), R = [[cos, -sin], [sin, cos]] (its GLSL, column-major
    mat3(cos, sin, 0, -sin, cos, 0, 0, 0, 1)); glTF's uvs and ours both run v down the image."""
    import numpy as np
    c, s = math.cos(rotation), math.sin(rotation)
    m = (np.array([[1, 0, offset[0]], [0, 1, offset[1]], [0, 0, 1]], float)
         @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([float(scale[0]), float(scale[1]), 1.0]))
    return tuple(float(x) for x in m[:2].reshape(-1))
