"""Properties-editor panels and the Shader Editor's Add-menu entry."""

import bpy

from ..nodes import material as material_tree
from ..nodes.groups import BUILDERS
from . import manual, render_settings, shading, sync


def _draw_report(layout) -> None:
    """The last sync's error and messages, one line each."""
    report = sync.last_report
    if report.error is not None:
        layout.label(text=report.error, icon="ERROR")
    for message in report.messages:
        if message != report.error:
            layout.label(text=message, icon="INFO")


def _draw_props(layout, owner, names):
    layout.use_property_split = True
    layout.use_property_decorate = False
    for name in names:
        layout.prop(owner, name)


class _PropertiesPanel:
    """Where every fixed-function panel lives: the Properties editor, with
    a help button in its header opening its section of the manual."""

    bl_label = "Fixed Function"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    manual_section = ""

    def draw_header_preset(self, context):
        manual.help_button(self.layout, self.manual_section)


class MATERIAL_PT_fixed_function(_PropertiesPanel, bpy.types.Panel):
    bl_context = "material"
    manual_section = manual.MATERIAL

    @classmethod
    def poll(cls, context):
        return context.material is not None

    def draw_header(self, context):
        self.layout.prop(context.material.fixed_function, "enabled", text="")

    def draw(self, context):
        ff = context.material.fixed_function
        layout = self.layout
        layout.operator_menu_enum("fixed_function.apply_preset", "preset", text="Preset", icon="PRESET")
        layout.active = ff.enabled
        _draw_props(layout, ff, ("model", "shade_model", "ambient", "diffuse", "specular", "emission", "shininess"))
        col = layout.column(heading="glColor")
        _draw_props(col, ff, ("color_material",))
        if ff.color_material != "NONE":
            _draw_props(col, ff, ("color_source",))
            if ff.color_source == "ATTRIBUTE":
                mesh = _active_mesh(context)
                if mesh is not None:
                    col.prop_search(ff, "color_attribute", mesh, "color_attributes", text="Color Attribute")
                else:
                    _draw_props(col, ff, ("color_attribute",))
        _draw_props(layout, ff, ("alpha", "alpha_test"))
        if ff.alpha_test not in ("NONE", "NEVER", "ALWAYS"):
            _draw_props(layout, ff, ("alpha_reference",))
        _draw_props(layout, ff, ("blend",))
        _draw_props(layout, ff, ("texture_mode",))
        if ff.texture_mode != "NONE":
            layout.label(text="Link a texture into the generated Texture node's inputs", icon="TEXTURE")
        for engine in material_tree.shadowed_engines(context.material):
            layout.label(text=f"This material's own {engine.title()} output still wins there", icon="ERROR")
        if not sync.writable(context.material):
            layout.label(text="Linked from a library: its lighting is read, not rebuilt", icon="LIBRARY_DATA_DIRECT")
        layout.operator("fixed_function.sync", icon="FILE_REFRESH")
        _draw_report(layout)


def _active_mesh(context):
    """The active object's mesh, whose colour attributes the name field
    offers (None: a plain text field)."""
    obj = getattr(context, "object", None)
    return obj.data if obj is not None and obj.type == "MESH" else None


class DATA_PT_fixed_function_light(_PropertiesPanel, bpy.types.Panel):
    bl_context = "data"
    manual_section = manual.LIGHT

    @classmethod
    def poll(cls, context):
        return context.light is not None

    def draw(self, context):
        light = context.light
        layout = self.layout
        _draw_props(layout, light.fixed_function, ("space", "ambient", "diffuse", "specular"))
        col = layout.column(heading="Attenuation")
        if light.type == "SUN":
            col.label(text="Directional light: no attenuation", icon="INFO")
        else:
            _draw_props(col, light.fixed_function, ("constant_attenuation", "linear_attenuation",
                                                    "quadratic_attenuation"))
        if light.type == "SPOT":
            _draw_props(layout, light.fixed_function, ("spot_exponent",))
            layout.label(text="Cutoff is half the Spot Size; Blend is ignored", icon="INFO")
        if light.type == "AREA":
            layout.label(text="Area lights act as a point light at their centre", icon="INFO")
        layout.label(text="Light colour tints every term; power is not used", icon="INFO")


class SCENE_PT_fixed_function(_PropertiesPanel, bpy.types.Panel):
    bl_context = "scene"
    manual_section = manual.SCENE

    def draw(self, context):
        layout = self.layout
        _draw_props(layout, context.scene.fixed_function,
                    ("global_ambient", "local_viewer", "two_sided", "clamp", "separate_specular", "cull_threshold",
                     "specialize"))
        fog = context.scene.fixed_function
        col = layout.column(heading="Fog")
        _draw_props(col, fog, ("fog_mode",))
        if fog.fog_mode != "NONE":
            _draw_props(col, fog, ("fog_color", "fog_start", "fog_end") if fog.fog_mode == "LINEAR"
                        else ("fog_color", "fog_density"))
            _draw_props(col, fog, ("fog_coordinate",))
        layout.operator("fixed_function.sync", icon="FILE_REFRESH")
        layout.operator("fixed_function.render_settings", icon="RENDER_STILL")
        note = render_settings.colour_note(context.scene)
        if note is not None:
            layout.label(text=note, icon="ERROR")
        if context.scene.render.engine == "CYCLES":
            layout.prop(context.scene.cycles, "shading_system", text="Open Shading Language (CPU)")
            line = shading.advice(context.scene)
            if line is not None:
                layout.label(text=line, icon="INFO")
        _draw_report(layout)


class NODE_MT_fixed_function_add(bpy.types.Menu):
    bl_label = "Fixed Function"

    def draw(self, context):
        for name in BUILDERS:
            self.layout.operator("fixed_function.add_group", text=name).group = name
        self.layout.separator()
        self.layout.operator("wm.url_open", text="Manual", icon="HELP").url = manual.url(manual.ADD_MENU)


def draw_add_menu(self, context):
    space = context.space_data
    if space is not None and getattr(space, "tree_type", "") == "ShaderNodeTree":
        self.layout.separator()
        self.layout.menu(NODE_MT_fixed_function_add.__name__)


classes = (MATERIAL_PT_fixed_function, DATA_PT_fixed_function_light, SCENE_PT_fixed_function,
           NODE_MT_fixed_function_add)
