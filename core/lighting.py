"""Fixed-function lighting state, independent of Blender.

Plain dataclasses describe the scene, lights and materials the way OpenGL 2.1
(section 2.14.1) sees them.  From them comes a small *state key*, in the spirit
of Mesa's fixed-function vertex program: it says exactly which terms a
material's lighting needs, so the node generator emits only those and a sync
can tell from the key alone whether anything has to be rebuilt.  The numeric
values (colour products, attenuation coefficients...) live apart from the key:
changing them updates sockets, never the tree's structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Sequence, cast, get_args

import numpy as np

from .expression import BASE_COLOUR, PRODUCTS, evaluate_fields, fields_function
from .identity import LightRef

RGB = tuple[float, float, float]

#: What can change over a frame range, per light and per material: a term
#: named here is built (and its value driven) even while it is zero, and
#: culling keeps a light with any of them.
LIGHT_CHANNELS = ("ambient", "diffuse", "specular", "attenuation", "spot", "transform", "visibility")
MATERIAL_CHANNELS = ("ambient", "diffuse", "specular", "emission", "shininess")

MODELS = ("LAMBERT", "PHONG", "BLINN_PHONG")

#: glShadeModel, and the per-pixel ideal: where a material is lit, every
#: pixel (PIXEL) or each face corner, interpolated (SMOOTH) or the face's
#: last corner for the whole face (FLAT).
ShadeModel = Literal["PIXEL", "SMOOTH", "FLAT"]
SHADE_MODELS: tuple[ShadeModel, ...] = get_args(ShadeModel)
#: The shade models lit per vertex.
VERTEX_SHADE_MODELS: tuple[ShadeModel, ...] = ("SMOOTH", "FLAT")
#: A GL light: positional (POINT), a positional cone (SPOT) or at infinity
#: (DIRECTIONAL).
LightKind = Literal["POINT", "SPOT", "DIRECTIONAL"]

#: glColorMaterial: which material colours follow the current colour
#: (glColor), by mode.
COLOR_MATERIAL = {"NONE": (), "AMBIENT_AND_DIFFUSE": ("ambient", "diffuse"), "AMBIENT": ("ambient",),
                  "DIFFUSE": ("diffuse",), "SPECULAR": ("specular",), "EMISSION": ("emission",)}
#: Where the current colour comes from: a colour attribute, or the object's colour.
COLOR_SOURCES = ("ATTRIBUTE", "OBJECT")
#: The GL texture environment (GL 2.1 table 3.22, RGB and RGBA textures).
TEXTURE_MODES = ("NONE", "MODULATE", "REPLACE", "DECAL", "ADD")
#: GL_FOG_MODE (GL 2.1 section 3.10), "NONE" for fog disabled, and the fog
#: coordinate: |z_eye| (what Mesa computes by default) or the radial eye
#: distance (NV_fog_distance's GL_EYE_RADIAL_NV).
FOG_MODES = ("NONE", "LINEAR", "EXP", "EXP2")
#: glAlphaFunc (GL 2.1 section 4.1.4), "NONE" for the test disabled.
ALPHA_TESTS = ("NONE", "NEVER", "LESS", "EQUAL", "LEQUAL", "GREATER", "NOTEQUAL", "GEQUAL", "ALWAYS")
#: glBlendFunc (GL 2.1 section 4.1.8): OPAQUE for blending off, ALPHA
#: (SRC_ALPHA, ONE_MINUS_SRC_ALPHA), ADD (ONE, ONE), MULTIPLY (DST_COLOR,
#: ZERO), PREMULTIPLIED (ONE, ONE_MINUS_SRC_ALPHA).
BLENDS = ("OPAQUE", "ALPHA", "ADD", "MULTIPLY", "PREMULTIPLIED")
#: The blends whose factors read the fragment's alpha.
ALPHA_BLENDS = ("ALPHA", "PREMULTIPLIED")
FOG_COORDINATES = ("DEPTH", "RADIAL")

#: Smallest attenuation denominator: kc + kl*d + kq*d^2 is floored here, so
#: kc = kl = kq = 0 (or a light on the surface with kc = 0) gives a finite
#: factor of at most 1 / ATTENUATION_FLOOR instead of a division by zero.
ATTENUATION_FLOOR = 1e-6


def finite(value: float, default: float) -> float:
    """``value``, or ``default`` where it is NaN or infinite (read from
    Blender, where the Python API can set either)."""
    value = float(value)
    return value if math.isfinite(value) else default


def _is_zero(c: RGB) -> bool:
    return c[0] == 0.0 and c[1] == 0.0 and c[2] == 0.0


@dataclass(frozen=True)
class SceneParams:
    global_ambient: RGB = (0.2, 0.2, 0.2)
    local_viewer: bool = False
    two_sided: bool = False
    clamp: bool = True
    #: the numeric fields (``expression.FIELDS["scene"]``) that change over
    #: time, or differ between the scenes sharing a material: the numbers
    #: reading them are driven, not constant
    varying: tuple[str, ...] = ()
    #: GL_SEPARATE_SPECULAR_COLOR: the specular terms are added after texturing
    separate_specular: bool = False
    #: fog (GL 2.1 section 3.10), with GL's defaults
    fog_mode: str = "NONE"  # of FOG_MODES
    fog_color: RGB = (0.0, 0.0, 0.0)
    fog_density: float = 1.0
    fog_start: float = 0.0
    fog_end: float = 1.0
    fog_coordinate: str = "DEPTH"  # of FOG_COORDINATES

    @property
    def ambient_varies(self) -> bool:
        """The global ambient is driven: a base term is built even while zero."""
        return "global_ambient" in self.varying

    @property
    def fog(self) -> str:
        """The fog mode that applies ("NONE" for an unknown one)."""
        return self.fog_mode if self.fog_mode in FOG_MODES else "NONE"


@dataclass(frozen=True)
class LightParams:
    """One GL light.  Colours are already the Blender light colour times the
    fixed-function term colour.  ``matrix`` is the light's 4x4 matrix (row
    major) in the frame named by ``space``.  ``name`` is the light's
    identity, unique in a scene (instances of one light differ): a
    ``LightId`` read from Blender, a plain name in the bpy-free cases."""

    name: LightRef
    kind: LightKind = "POINT"
    space: str = "WORLD"
    ambient: RGB = (0.0, 0.0, 0.0)
    diffuse: RGB = (1.0, 1.0, 1.0)
    specular: RGB = (1.0, 1.0, 1.0)
    constant_attenuation: float = 1.0
    linear_attenuation: float = 0.0
    quadratic_attenuation: float = 0.0
    spot_cutoff: float = math.pi  # radians, GL convention: pi means no cone
    spot_exponent: float = 0.0
    matrix: tuple = field(default=((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0),
                                   (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
    animated: tuple[str, ...] = ()  # of LIGHT_CHANNELS

    @property
    def positional(self) -> bool:
        return self.kind != "DIRECTIONAL"

    @property
    def attenuated(self) -> bool:
        """GL applies attenuation to positional lights; (1, 0, 0) is a no-op
        unless the coefficients are animated."""
        return self.positional and ("attenuation" in self.animated or (
            self.constant_attenuation, self.linear_attenuation, self.quadratic_attenuation) != (1.0, 0.0, 0.0))

    @property
    def spot_cos_cutoff(self) -> float:
        return math.cos(min(self.spot_cutoff, math.pi / 2.0))


@dataclass(frozen=True)
class MaterialParams:
    name: str
    model: str = "BLINN_PHONG"
    ambient: RGB = (0.2, 0.2, 0.2)
    diffuse: RGB = (0.8, 0.8, 0.8)
    specular: RGB = (0.0, 0.0, 0.0)
    emission: RGB = (0.0, 0.0, 0.0)
    shininess: float = 0.0
    animated: tuple[str, ...] = ()  # of MATERIAL_CHANNELS
    color_material: str = "NONE"  # of COLOR_MATERIAL
    color_source: str = "ATTRIBUTE"  # of COLOR_SOURCES
    color_attribute: str = ""  # "" is the mesh's default (render) colour attribute
    texture_mode: str = "NONE"  # of TEXTURE_MODES
    #: the diffuse colour's alpha, the lit fragment's alpha (in [0, 1])
    alpha: float = 1.0
    alpha_test: str = "NONE"  # of ALPHA_TESTS
    alpha_reference: float = 0.0  # clamped to [0, 1] as GL clamps it
    blend: str = "OPAQUE"  # of BLENDS

    @property
    def alpha_function(self) -> str:
        """The alpha test that decides anything: "NONE" for none, an
        unknown one, or ALWAYS (which passes every fragment)."""
        return self.alpha_test if self.alpha_test in ALPHA_TESTS[1:-1] else "NONE"

    @property
    def tracked(self) -> tuple[str, ...]:
        """The material colours the current colour replaces."""
        return COLOR_MATERIAL.get(self.color_material, ())

    @property
    def colour_source(self) -> str:
        """Which current colour the lighting reads ("" for none): a key
        field, since it decides which node feeds the tracked terms."""
        if not self.tracked:
            return ""
        return "OBJECT" if self.color_source == "OBJECT" else "ATTRIBUTE:" + self.color_attribute

    def at_most(self) -> "MaterialParams":
        """This material with its tracked colours at their largest (white,
        the current colour being clamped to [0, 1]): what the state key and
        culling must allow for, since the colour varies per point."""
        white: dict[str, Any] = {term: (1.0, 1.0, 1.0) for term in self.tracked}
        return replace(self, **white) if white else self


# --------------------------------------------------------------------------
# State key: which terms exist.  Equal keys mean equal tree structure.


@dataclass(frozen=True)
class LightKey:
    """Which terms one light needs in one material.  ``model`` is the
    specular model, "" without specular.  :attr:`signature` drops the
    light's identity and space: what a shared lighting group depends on."""

    name: LightRef
    kind: LightKind
    space: str
    attenuation: bool
    ambient: bool
    diffuse: bool
    specular: bool
    model: str = ""

    @property
    def positional(self) -> bool:
        return self.kind != "DIRECTIONAL"

    @property
    def spot(self) -> bool:
        return self.kind == "SPOT"

    @property
    def signature(self) -> "LightKey":
        return replace(self, name="", space="WORLD")

    @property
    def code(self) -> str:
        """A short readable form of the signature ("Point Spot Att A D S-Blinn")."""
        parts = ["Point" if self.positional else "Sun"]
        parts += [tag for tag, on in (("Spot", self.spot), ("Att", self.attenuation), ("A", self.ambient),
                                      ("D", self.diffuse)) if on]
        if self.specular:
            parts.append("S-" + {"PHONG": "Phong", "BLINN_PHONG": "Blinn"}[self.model])
        return " ".join(parts)


@dataclass(frozen=True)
class MaterialKey:
    model: str
    local_viewer: bool
    two_sided: bool
    clamp: bool
    base: bool
    lights: tuple[LightKey, ...]
    #: glColorMaterial mode (``COLOR_MATERIAL``) and where the colour comes from
    color_material: str = "NONE"
    colour_source: str = ""
    texture: str = "NONE"
    #: the specular terms are summed apart and added after the texture
    #: (only where there is a texture and a specular term: otherwise the
    #: same image either way)
    separate_specular: bool = False
    #: fog after the colour sum (``FOG_MODES``) and its coordinate; "NONE"
    #: and "DEPTH" where there is no fog.  Left out of the text form where
    #: unused (:meth:`digest`), so a tree built before they existed is not
    #: rebuilt for them
    fog: str = field(default="NONE", repr=False)
    fog_coordinate: str = field(default="DEPTH", repr=False)
    #: the alpha test's function (``ALPHA_TESTS``; "NONE" without one)
    alpha_test: str = field(default="NONE", repr=False)
    #: the blend (``BLENDS``; "OPAQUE" without one)
    blend: str = field(default="OPAQUE", repr=False)

    @property
    def needs_normal(self) -> bool:
        return any(lk.diffuse or lk.specular for lk in self.lights)

    @property
    def needs_view(self) -> bool:
        return any(lk.specular for lk in self.lights)

    def digest(self) -> str:
        """A stable text form, stored on the material to detect changes
        (the fog and the alpha test only where they are on)."""
        extra = f", fog={self.fog!r}, fog_coordinate={self.fog_coordinate!r}" if self.fog != "NONE" else ""
        extra += f", alpha_test={self.alpha_test!r}" if self.alpha_test != "NONE" else ""
        extra += f", blend={self.blend!r}" if self.blend != "OPAQUE" else ""
        return repr(self) + (f"[{extra[2:]}]" if extra else "")


@dataclass(frozen=True)
class LightProducts:
    """Per light and material, the products GL precomputes (Mesa does too)."""

    ambient: RGB
    diffuse: RGB
    specular: RGB


def light_products(material: MaterialParams, light: LightParams) -> LightProducts:
    """The products (``expression.PRODUCTS``); no highlight for LAMBERT."""
    ambient, diffuse, specular = (cast(RGB, product(material, light, None)) for product in _PRODUCTS)
    return LightProducts(ambient=ambient, diffuse=diffuse,
                         specular=(0.0, 0.0, 0.0) if material.model == "LAMBERT" else specular)


_PRODUCTS = tuple(fields_function(PRODUCTS[term]) for term in ("ambient", "diffuse", "specular"))


def base_colour(material: MaterialParams, scene: SceneParams) -> RGB:
    """Emission plus the material's share of the global ambient light
    (``expression.BASE_COLOUR``)."""
    return cast(RGB, evaluate_fields(BASE_COLOUR, material, scene=scene))


def material_key(material: MaterialParams, lights: Sequence[LightParams],
                 scene: SceneParams, specialize: bool = True) -> MaterialKey:
    """The terms ``material`` needs under ``lights``.  A term is needed
    where its colour product is not zero or one of its factors is animated.
    ``specialize=False`` gives the everything-on key (every term that
    applies to a light's kind, zero or not), the tree a non-specializing
    implementation would run."""
    texture = material.texture_mode if material.texture_mode in TEXTURE_MODES else "NONE"
    colour = dict(color_material=material.color_material if material.tracked else "NONE",
                  colour_source=material.colour_source, texture=texture, **fog_fields(scene),
                  **({"alpha_test": material.alpha_function} if material.alpha_function != "NONE" else {}),
                  **({"blend": material.blend} if material.blend in BLENDS[1:] else {}))
    if not specialize:
        model = material.model if material.model != "LAMBERT" else "BLINN_PHONG"
        return MaterialKey(
            model=model, local_viewer=scene.local_viewer, two_sided=scene.two_sided, clamp=scene.clamp,
            base=True, lights=tuple(LightKey(name=l.name, kind=l.kind, space=l.space, attenuation=l.positional,
                                             ambient=True, diffuse=True, specular=True, model=model)
                                    for l in lights),
            separate_specular=scene.separate_specular and texture != "NONE" and bool(lights), **colour)
    light_keys = []
    probe = material.at_most()
    for light in lights:
        products = light_products(probe, light)
        ambient, diffuse, specular = (_needed(products.ambient, "ambient", material, light),
                                      _needed(products.diffuse, "diffuse", material, light),
                                      _needed(products.specular, "specular", material, light))
        specular = specular and material.model != "LAMBERT"
        if not (ambient or diffuse or specular):
            continue  # this light adds nothing to this material
        light_keys.append(LightKey(
            name=light.name, kind=light.kind, space=light.space,
            attenuation=light.attenuated, ambient=ambient, diffuse=diffuse,
            specular=specular, model=material.model if specular else ""))
    model = material.model if any(lk.specular for lk in light_keys) else "LAMBERT"
    base = (not _is_zero(base_colour(probe, scene)) or scene.ambient_varies
            or bool({"ambient", "emission"} & set(material.animated)))
    return MaterialKey(
        model=model,
        local_viewer=scene.local_viewer and model != "LAMBERT",
        two_sided=scene.two_sided,
        clamp=scene.clamp,
        base=base,
        lights=tuple(light_keys),
        separate_specular=scene.separate_specular and texture != "NONE" and any(lk.specular for lk in light_keys),
        **colour,
    )


def fog_fields(scene: SceneParams) -> dict[str, str]:
    """The key's fog fields for ``scene``: its mode and coordinate, or
    none (the defaults) without fog."""
    if scene.fog == "NONE":
        return {}
    coordinate = scene.fog_coordinate if scene.fog_coordinate in FOG_COORDINATES else "DEPTH"
    return {"fog": scene.fog, "fog_coordinate": coordinate}


def separate_specular(material: MaterialParams, scene: SceneParams) -> bool:
    """Whether vertices carry their specular sum apart: per vertex this
    changes the image even without a texture (GL sums the two colours per
    fragment, after interpolating each)."""
    return scene.separate_specular and material.model != "LAMBERT"


def _needed(product: RGB, term: str, material: MaterialParams, light: LightParams) -> bool:
    return not _is_zero(product) or term in material.animated or term in light.animated


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors; zero vectors stay zero (as Blender's Vector Math does)."""
    v = np.asarray(v, float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), 0.0)


def light_frame(light: LightParams, camera_matrix: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """World-space position and unit +Z axis of a light.  A CAMERA-space light
    has its matrix read in the camera's frame (GL's identity-modelview light)."""
    m = np.asarray(light.matrix, float)
    if light.space == "CAMERA" and camera_matrix is not None:
        m = np.asarray(camera_matrix, float) @ m
    return m[:3, 3].copy(), normalize(m[:3, 2])
