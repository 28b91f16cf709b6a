"""``bpy.ops.fixed_function.navigate``: modal navigation in the 3D Viewport,
on the scene camera when looking through it, else on the viewport view."""

import time

import bpy

from ..navigation.session import CANCEL, CameraTarget, NavigationSession, ViewTarget
from .navigate_step import MODE_ITEMS

TICK_SECONDS = 1.0 / 60.0


class FIXED_FUNCTION_OT_navigate(bpy.types.Operator):
    """Navigate the camera or view interactively (five classic modes).

    Like ``navigate_step``, a camera whose rotation a constraint sets gets a
    WARNING on invoke and then moves its location only; one whose whole
    transform a constraint sets gets a WARNING and the operator CANCELLED.
    """

    bl_idname = "fixed_function.navigate"
    bl_label = "Fixed-Function Navigation"
    bl_description = "Navigate the camera or view interactively (five classic modes)"
    bl_options = {"REGISTER", "UNDO", "BLOCKING", "GRAB_CURSOR"}

    mode: bpy.props.EnumProperty(name="Mode", items=MODE_ITEMS, default="FLY", description="The navigation mode")

    @classmethod
    def poll(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D" and context.region_data is not None

    def invoke(self, context, event):
        rv3d = context.region_data
        camera = context.scene.camera
        target = CameraTarget(camera) if rv3d.view_perspective == "CAMERA" and camera else ViewTarget(rv3d)
        if target.override is not None:
            self.report({"WARNING"}, target.override.message())
            if not target.override.keeps_location:
                return {"CANCELLED"}
        self.session = NavigationSession(self.mode, target, time.perf_counter())
        self.timer = context.window_manager.event_timer_add(TICK_SECONDS, window=context.window)
        context.window_manager.modal_handler_add(self)
        context.area.header_text_set(self.session.header())
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "TIMER":
            self.session.tick(time.perf_counter())
            context.area.header_text_set(self.session.header())
            return {"RUNNING_MODAL"}
        action = self.session.handle(event)
        if action is None:
            return {"RUNNING_MODAL"}
        context.window_manager.event_timer_remove(self.timer)
        context.area.header_text_set(None)
        if action == CANCEL:
            return {"CANCELLED"}
        self.session.target.confirm(context.scene)  # auto-key on confirm only
        return {"FINISHED"}
