"""``bpy.ops.fixed_function.navigate_step``: one navigation increment on the
scene camera, for scripts and headless batches, through the same
controllers as the modal operator."""

import bpy

from ...core.navigation import CONTROLLERS, Motion, controller_for
from ..navigation import state as navigation_state

MODE_ITEMS = [(m, m.replace("_", " ").title(), "") for m in CONTROLLERS]


class FIXED_FUNCTION_OT_navigate_step(bpy.types.Operator):
    """Move the scene camera by one increment of a navigation mode"""

    bl_idname = "fixed_function.navigate_step"
    bl_label = "Navigation Step"
    bl_options = {"REGISTER", "UNDO"}

    mode: bpy.props.EnumProperty(name="Mode", items=MODE_ITEMS, default="FLY")
    rotate: bpy.props.FloatVectorProperty(name="Rotate", size=3, subtype="EULER",
                                          description="Radians about the world axes (Rotate/Translate) "
                                                      "or the camera axes (Fly), X then Y then Z")
    translate: bpy.props.FloatVectorProperty(name="Translate", size=3, subtype="TRANSLATION",
                                             description="World axes (Rotate/Translate, the eye in Look At) "
                                                         "or camera axes (Fly, Mouselook)")
    mouse: bpy.props.FloatVectorProperty(name="Mouse", size=2, description="Mouse move in pixels, y up")
    target: bpy.props.FloatVectorProperty(name="Target", size=3, subtype="TRANSLATION",
                                          description="Moves the look-at point (Look At, Rolling Ball)")
    radius: bpy.props.FloatProperty(name="Ball Radius", default=300.0, min=1e-3,
                                    description="Rolling-ball radius in pixels")

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        return True

    def execute(self, context):
        camera = context.scene.camera
        options = {"radius": self.radius} if self.mode == "ROLLING_BALL" else {}
        controller = controller_for(self.mode, **options)
        state = navigation_state.load(camera)
        motion = Motion(rotate=tuple(self.rotate), translate=tuple(self.translate),
                        mouse=tuple(self.mouse), target=tuple(self.target))
        matrix = controller.step(navigation_state.matrix_of(camera), motion, state)
        navigation_state.write(camera, matrix, state)
        return {"FINISHED"}
