"""``bpy.ops.fixed_function.sync``: bring the scene's materials up to date."""

import bpy

from .. import sync


class FIXED_FUNCTION_OT_sync(bpy.types.Operator):
    """Rebuild or update the fixed-function lighting of every enabled material, and repair any damaged generated tree"""

    bl_idname = "fixed_function.sync"
    bl_label = "Sync Fixed-Function Lighting"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        report = sync.sync_scene(context.scene, verify=True)  # also repairs damaged generated trees
        for message in report.messages:
            self.report({"WARNING"}, "Fixed Function: " + message)
        if report.error is not None:
            self.report({"ERROR"}, "Fixed Function: " + report.error)
            return {"CANCELLED"}
        self.report({"INFO"}, "Fixed Function: " + report.summary())
        return {"FINISHED"}
