"""The engine's settings and panels, and Blender's own panels shown for it.

Blender shows a properties panel for an engine only if the engine is in
the panel's ``COMPAT_ENGINES``.  The panels that apply to a rasteriser
(output and format, frame range, colour management, the film's
transparency, camera, light and object data, material slots and viewport
display) get ``FIXED_FUNCTION`` on register and lose it again on
unregister; the fixed-function panels are shown for every engine already.
"""

from __future__ import annotations

import bpy
from bpy.props import IntProperty

from .scene import DEFAULT_BLEND_LAYERS

ENGINE = "FIXED_FUNCTION"
#: The most samples a frame draws: Cycles' own limit, so ``--samples`` means
#: the same number for every engine.
MAX_SAMPLES = 1 << 24
#: The most layers Blend Layers peels: the oracle's own limit (``BLEND_LAYERS``).
MAX_BLEND_LAYERS = 64
#: Blender's panels the engine uses besides those Blender marks as for any
#: engine ('BLENDER_RENDER' in their COMPAT_ENGINES); missing ones (another
#: Blender version) are skipped.
PANELS = ("RENDER_PT_opengl_film", "EEVEE_MATERIAL_PT_context_material", "DATA_PT_EEVEE_light",
          "DATA_PT_spot")
#: Panels marked for any engine that a rasteriser has nothing for.
EXCLUDED = ("RENDER_PT_post_processing",)


class FixedFunctionRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(name="Samples", default=1, min=1, max=MAX_SAMPLES, soft_max=64,
                         description="Samples per pixel: 1 draws at each pixel centre exactly (GL's aliased "
                                     "image); more move the image by sub-pixel offsets and average (antialiasing)")
    blend_layers: IntProperty(name="Blend Layers", default=DEFAULT_BLEND_LAYERS, min=1, max=MAX_BLEND_LAYERS,
                              description="The most blended surfaces a pixel draws, nearest first (depth peeling: "
                                          "each layer draws the blended objects once more); farther ones are left "
                                          "out, and the report says where")


class RENDER_PT_fixed_function_engine(bpy.types.Panel):
    bl_label = "Sampling"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        from .report import last_report
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(context.scene.fixed_function_render, "samples")
        layout.prop(context.scene.fixed_function_render, "blend_layers")
        layout.prop(context.scene.render, "preview_pixel_size", text="Viewport Pixel Size")
        for line in last_report.lines():
            layout.label(text=line, icon="INFO")


classes = (FixedFunctionRenderSettings, RENDER_PT_fixed_function_engine)


def compatible_panels() -> list:
    """Blender's panels shown for the engine."""
    found = []
    for name in dir(bpy.types):
        panel = getattr(bpy.types, name, None)
        if not isinstance(panel, type) or not issubclass(panel, bpy.types.Panel) or name in EXCLUDED:
            continue
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if isinstance(engines, set) and ("BLENDER_RENDER" in engines or name in PANELS):
            found.append(panel)
    return found


def register() -> None:
    bpy.types.Scene.fixed_function_render = bpy.props.PointerProperty(type=FixedFunctionRenderSettings)
    for panel in compatible_panels():
        panel.COMPAT_ENGINES.add(ENGINE)


def unregister() -> None:
    for panel in compatible_panels():
        panel.COMPAT_ENGINES.discard(ENGINE)
    del bpy.types.Scene.fixed_function_render
