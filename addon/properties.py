"""Fixed-function settings on scenes, materials and lights (GL defaults).

Changing a setting re-syncs the scene, so what an artist sees follows the
panel at once.  Values arriving through the Python API are clamped by RNA
to the ranges below; non-finite values are replaced when read (see
``scene_state``), never passed on to a render.
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, StringProperty

from ..core.culling import DEFAULT_THRESHOLD as DEFAULT_CULL_THRESHOLD


def _resync(self, context: bpy.types.Context) -> None:
    """Sync what the edited setting can affect: one material for a material
    setting; nothing for a light no object of a scene uses (so building a
    scene by script does not rebuild it once per light); the scene
    otherwise.  Never raises (the sync reports its own failures)."""
    from . import sync
    scene = getattr(context, "scene", None) if context is not None else None
    if scene is None:
        return
    owner = self.id_data
    if isinstance(owner, bpy.types.Material):
        sync.sync_scene(scene, only=owner, edited=self)
    elif isinstance(owner, bpy.types.Light):
        if any(o.data == owner and o.users_scene for o in bpy.data.objects if o.type == "LIGHT"):
            sync.sync_scene(scene, edited=self)
    else:
        sync.sync_scene(scene, edited=self)


def _colour(name: str, default: float, description: str) -> FloatVectorProperty:
    return FloatVectorProperty(name=name, subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                               default=(default,) * 3, description=description, update=_resync)


class FixedFunctionScene(bpy.types.PropertyGroup):
    global_ambient: _colour("Global Ambient", 0.2, "GL_LIGHT_MODEL_AMBIENT: ambient light with no source")
    local_viewer: BoolProperty(name="Local Viewer", default=False, update=_resync,
                               description="Specular view vector from each point to the camera "
                                           "(GL_LIGHT_MODEL_LOCAL_VIEWER); off: the camera's backward axis")
    two_sided: BoolProperty(name="Two Sided", default=False, update=_resync,
                            description="Light back faces with the flipped normal (GL_LIGHT_MODEL_TWO_SIDE)")
    clamp: BoolProperty(name="Clamp", default=True, update=_resync,
                        description="Clamp the lit colour to [0, 1], as fixed-function hardware does")
    cull_threshold: FloatProperty(name="Cull Threshold", default=DEFAULT_CULL_THRESHOLD, min=0.0, max=1.0,
                                  precision=6, update=_resync,
                                  description="Leave lights out of an object's materials while the sum of their "
                                              "attenuated, spot-limited contributions stays below this everywhere "
                                              "on the object (default: half an 8-bit step at black; 0 keeps every "
                                              "light; animated lights and moving objects are never culled)")
    separate_specular: BoolProperty(name="Separate Specular", default=False, update=_resync,
                                    description="GL_SEPARATE_SPECULAR_COLOR: add the specular terms after "
                                                "texturing, so highlights stay white on dark textures "
                                                "(GL_LIGHT_MODEL_COLOR_CONTROL)")
    fog_mode: EnumProperty(name="Fog Mode", items=[
        ("NONE", "None", "No fog (GL_FOG disabled)"),
        ("LINEAR", "Linear", "GL_LINEAR: f = (End - c) / (End - Start); Start = End gives f = End - c"),
        ("EXP", "Exp", "GL_EXP: f = exp(-Density c)"),
        ("EXP2", "Exp2", "GL_EXP2: f = exp(-(Density c)^2)"),
    ], default="NONE", update=_resync,
        description="GL_FOG_MODE: blend the colour toward the fog colour with the eye distance c: "
                    "f C + (1 - f) Fog Colour, f clamped to [0, 1], alpha unchanged")
    fog_color: _colour("Fog Colour", 0.0, "GL_FOG_COLOR: the colour a fragment fades to")
    fog_density: FloatProperty(name="Fog Density", default=1.0, min=0.0, soft_max=10.0, precision=4, update=_resync,
                               description="GL_FOG_DENSITY, of the Exp and Exp2 modes (0: no fog)")
    fog_start: FloatProperty(name="Fog Start", default=0.0, precision=4, update=_resync, unit="LENGTH",
                             description="GL_FOG_START: where Linear fog begins (f = 1)")
    fog_end: FloatProperty(name="Fog End", default=1.0, precision=4, update=_resync, unit="LENGTH",
                           description="GL_FOG_END: where Linear fog is complete (f = 0)")
    fog_coordinate: EnumProperty(name="Fog Coordinate", items=[
        ("DEPTH", "Depth", "c = |z_eye|, the distance along the camera's axis (what Mesa computes by default)"),
        ("RADIAL", "Radial", "c = the distance to the camera (NV_fog_distance's GL_EYE_RADIAL_NV)"),
    ], default="DEPTH", update=_resync, description="The eye distance c the fog factor reads")
    specialize: BoolProperty(name="Specialize", default=True, update=_resync,
                             description="Build only the terms each material needs. Off: evaluate every "
                                         "term, even zero ones (the same image, slower; for comparison)")


MODEL_ITEMS = [
    ("LAMBERT", "Lambert", "Ambient and diffuse only"),
    ("PHONG", "Phong", "Specular from the reflected vector: (r.v)^n"),
    ("BLINN_PHONG", "Blinn-Phong", "Specular from the half vector: (n.h)^n (the OpenGL model)"),
]


SHADE_MODEL_ITEMS = [
    ("PIXEL", "Per Pixel", "Light every pixel (the ideal the fixed-function pipeline approximated)"),
    ("SMOOTH", "Smooth (Gouraud)", "glShadeModel(GL_SMOOTH): light each face corner, interpolate the colours "
                                   "across each triangle"),
    ("FLAT", "Flat", "glShadeModel(GL_FLAT): each face takes the lit colour of its last corner"),
]
COLOR_MATERIAL_ITEMS = [
    ("NONE", "None", "The material's own colours (GL_COLOR_MATERIAL disabled)"),
    ("AMBIENT_AND_DIFFUSE", "Ambient and Diffuse", "The current colour is the ambient and diffuse colour "
                                                   "(glColorMaterial's default mode)"),
    ("AMBIENT", "Ambient", "The current colour is the ambient colour"),
    ("DIFFUSE", "Diffuse", "The current colour is the diffuse colour"),
    ("SPECULAR", "Specular", "The current colour is the specular colour"),
    ("EMISSION", "Emission", "The current colour is the emission colour"),
]
COLOR_SOURCE_ITEMS = [
    ("ATTRIBUTE", "Color Attribute", "A colour attribute of the mesh, per vertex or corner (glColor per vertex)"),
    ("OBJECT", "Object Color", "The object's colour (Object Properties > Viewport Display > Color): "
                               "one material for many objects in different colours"),
]
TEXTURE_MODE_ITEMS = [
    ("NONE", "None", "No texture"),
    ("MODULATE", "Modulate", "Lit colour times the texture colour"),
    ("REPLACE", "Replace", "The texture colour, unlit"),
    ("DECAL", "Decal", "The texture over the lit colour, by its alpha"),
    ("ADD", "Add", "Lit colour plus the texture colour"),
]


ALPHA_TEST_ITEMS = [
    ("NONE", "None", "No alpha test (GL_ALPHA_TEST disabled): every fragment is drawn"),
    ("NEVER", "Never", "GL_NEVER: every fragment is discarded"),
    ("LESS", "Less", "GL_LESS: drawn where alpha < reference"),
    ("EQUAL", "Equal", "GL_EQUAL: drawn where alpha = reference"),
    ("LEQUAL", "Less or Equal", "GL_LEQUAL: drawn where alpha <= reference"),
    ("GREATER", "Greater", "GL_GREATER: drawn where alpha > reference"),
    ("NOTEQUAL", "Not Equal", "GL_NOTEQUAL: drawn where alpha differs from the reference"),
    ("GEQUAL", "Greater or Equal", "GL_GEQUAL: drawn where alpha >= reference (glTF's MASK at its cutoff)"),
    ("ALWAYS", "Always", "GL_ALWAYS: every fragment is drawn"),
]


BLEND_ITEMS = [
    ("OPAQUE", "Opaque", "No blending (GL_BLEND disabled): the fragment replaces what is behind"),
    ("ALPHA", "Alpha", "glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA): alpha C + (1 - alpha) behind"),
    ("ADD", "Add", "glBlendFunc(GL_ONE, GL_ONE): C + behind"),
    ("MULTIPLY", "Multiply", "glBlendFunc(GL_DST_COLOR, GL_ZERO): C x behind"),
    ("PREMULTIPLIED", "Premultiplied", "glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA): C + (1 - alpha) behind"),
]


class FixedFunctionMaterial(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Fixed Function", default=False, update=_resync,
                          description="Light this material with fixed-function lighting "
                                      "(the original nodes are kept and come back when turned off)")
    model: EnumProperty(name="Model", items=MODEL_ITEMS, default="BLINN_PHONG", update=_resync,
                        description="The lighting model: Lambert (no specular), Phong or Blinn-Phong (GL's own)")
    ambient: _colour("Ambient", 0.2, "GL_AMBIENT of the material")
    diffuse: _colour("Diffuse", 0.8, "GL_DIFFUSE of the material")
    specular: _colour("Specular", 0.0, "GL_SPECULAR of the material")
    emission: _colour("Emission", 0.0, "GL_EMISSION of the material")
    shininess: FloatProperty(name="Shininess", default=0.0, min=0.0, max=1e6, soft_max=128.0,
                             update=_resync, description="GL_SHININESS: specular exponent (GL allows 0 to 128)")
    shade_model: EnumProperty(name="Shading", items=SHADE_MODEL_ITEMS, default="PIXEL", update=_resync,
                              description="Where lighting is evaluated: per pixel, or per vertex as the "
                                          "fixed-function pipeline did (meshes only: a generated Geometry "
                                          "Nodes modifier lights each corner)")
    color_material: EnumProperty(name="Color Material", items=COLOR_MATERIAL_ITEMS, default="NONE", update=_resync,
                                 description="GL_COLOR_MATERIAL: which material colour follows the current colour")
    color_source: EnumProperty(name="Color Source", items=COLOR_SOURCE_ITEMS, default="ATTRIBUTE", update=_resync,
                               description="Where the current colour (glColor) comes from")
    color_attribute: StringProperty(name="Color Attribute", default="", update=_resync,
                                    description="The colour attribute's name; empty: the mesh's default "
                                                "(render) colour attribute")
    alpha: FloatProperty(name="Alpha", default=1.0, min=0.0, max=1.0, update=_resync,
                         description="The diffuse colour's alpha (GL_DIFFUSE's fourth value): the lit fragment's "
                                     "alpha, which the Alpha Test reads")
    alpha_test: EnumProperty(name="Alpha Test", items=ALPHA_TEST_ITEMS, default="NONE", update=_resync,
                             description="glAlphaFunc: discard the fragments whose alpha fails this comparison "
                                         "with the reference (GL_ALPHA_TEST); what is behind shows through")
    blend: EnumProperty(name="Blend", items=BLEND_ITEMS, default="OPAQUE", update=_resync,
                        description="glBlendFunc: how the fragment combines with what is behind it, drawn back "
                                    "to front (GL_BLEND); a blended surface hides nothing behind it")
    alpha_reference: FloatProperty(name="Alpha Reference", default=0.0, min=0.0, max=1.0, update=_resync,
                                   description="glAlphaFunc's reference value, in [0, 1]")
    texture_mode: EnumProperty(name="Texture", items=TEXTURE_MODE_ITEMS, default="NONE", update=_resync,
                               description="GL_TEXTURE_ENV_MODE: how the texture linked into the generated "
                                           "Texture node combines with the lit colour")


SPACE_ITEMS = [
    ("WORLD", "World", "Fixed in the world"),
    ("CAMERA", "Camera", "Transform read in the active camera's frame: a headlight"),
]


class FixedFunctionLight(bpy.types.PropertyGroup):
    ambient: _colour("Ambient", 0.0, "GL_AMBIENT of the light (times the light colour)")
    diffuse: _colour("Diffuse", 1.0, "GL_DIFFUSE of the light (times the light colour)")
    specular: _colour("Specular", 1.0, "GL_SPECULAR of the light (times the light colour)")
    constant_attenuation: FloatProperty(name="Constant", default=1.0, min=0.0, max=1e9, soft_max=10.0,
                                        update=_resync, description="kc in 1 / (kc + kl d + kq d^2)")
    linear_attenuation: FloatProperty(name="Linear", default=0.0, min=0.0, max=1e9, soft_max=10.0,
                                      update=_resync, description="kl in 1 / (kc + kl d + kq d^2)")
    quadratic_attenuation: FloatProperty(name="Quadratic", default=0.0, min=0.0, max=1e9, soft_max=10.0,
                                         update=_resync, description="kq in 1 / (kc + kl d + kq d^2)")
    spot_exponent: FloatProperty(name="Spot Exponent", default=0.0, min=0.0, max=128.0, update=_resync,
                                 description="GL_SPOT_EXPONENT: falloff from the cone's axis (0 to 128)")
    space: EnumProperty(name="Space", items=SPACE_ITEMS, default="WORLD", update=_resync,
                        description="Where the light's transform is read: in the world, or in the active "
                                    "camera's frame (a headlight)")


classes = (FixedFunctionScene, FixedFunctionMaterial, FixedFunctionLight)

POINTERS = (
    (bpy.types.Scene, FixedFunctionScene),
    (bpy.types.Material, FixedFunctionMaterial),
    (bpy.types.Light, FixedFunctionLight),
)


def register() -> None:
    for owner, group in POINTERS:
        owner.fixed_function = bpy.props.PointerProperty(type=group)


def unregister() -> None:
    for owner, _group in reversed(POINTERS):
        del owner.fixed_function
