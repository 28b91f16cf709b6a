"""``bpy.ops.fixed_function.render_settings``: the batch command's render
settings in one click (see ``addon.render_settings``)."""

import bpy

from .. import render_settings


class FIXED_FUNCTION_OT_render_settings(bpy.types.Operator):
    """Render as GL does, noise-free at one sample: pixel-centre samples, no adaptive sampling, denoising or bounces, persistent data, the Standard view transform"""  # noqa: E501 - Blender shows the docstring as the button's one-line tooltip

    bl_idname = "fixed_function.render_settings"
    bl_label = "Use Fixed-Function Render Settings"
    bl_options = {"REGISTER", "UNDO"}

    samples: bpy.props.IntProperty(name="Samples", default=1, min=1, soft_max=64,
                                   description="Samples per pixel: 1 is exactly GL (aliased like GL), "
                                               "more antialias")

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        render_settings.apply(context.scene, self.samples)
        self.report({"INFO"}, f"Fixed Function: render settings for {self.samples} sample"
                              f"{'s' if self.samples != 1 else ''} per pixel")
        return {"FINISHED"}
