"""``bpy.ops.fixed_function.apply_preset``: one of the classic GL materials,
or the active material's Principled BSDF converted."""

import bpy

from ...core.presets import PRESETS
from .. import material_setup, sync

ITEMS = [("CONVERT_PRINCIPLED", "From Principled BSDF", "Convert this material's Principled BSDF")] + [
    (name.upper().replace(" ", "_"), name.title(),
     f"The classic OpenGL {name} material (Blinn-Phong, shininess {params.shininess:.3g})")
    for name, params in PRESETS.items()]


class FIXED_FUNCTION_OT_apply_preset(bpy.types.Operator):
    """Set the material's fixed-function colours from a classic OpenGL material or its Principled BSDF"""

    bl_idname = "fixed_function.apply_preset"
    bl_label = "Apply Fixed-Function Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(name="Preset", items=ITEMS,
                                   description="A classic OpenGL material, or this material's Principled BSDF "
                                               "converted")

    @classmethod
    def poll(cls, context):
        material = getattr(context, "material", None)
        if material is not None and not sync.writable(material):
            cls.poll_message_set("The material is linked from a library")
            return False
        return material is not None

    def execute(self, context):
        material = context.material
        conversion = None
        if self.preset == "CONVERT_PRINCIPLED":
            conversion = material_setup.principled_conversion(material)
            if conversion is None:
                self.report({"ERROR"}, f"Material {material.name!r} has no Principled BSDF")
                return {"CANCELLED"}
        with sync.deferred(context.scene, only=material):  # one sync for every property set
            if conversion is not None:
                material_setup.apply_conversion(material, conversion, context.scene)
            else:
                material_setup.apply_preset(material, self.preset.replace("_", " ").lower())
            material.fixed_function.enabled = True
        if conversion is not None and conversion.notes:
            self.report({"WARNING"}, f"Material {material.name!r}: " + "; ".join(conversion.notes))
        return {"FINISHED"}
