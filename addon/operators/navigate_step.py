"""``bpy.ops.fixed_function.navigate_step``: one navigation increment on the
scene camera, for scripts and headless batches, through the same
controllers as the modal operator."""

import bpy

from ...core.navigation import CONTROLLERS, Motion, controller_for
from ...core.navigation.math3d import representable
from ..navigation import state as navigation_state

#: What each mode does, for its tooltip.
MODES = {
    "ROTATE_TRANSLATE": "Absolute: angles about the world axes and a world position, summed",
    "LOOKAT": "Absolute: gluLookAt(eye, target, up = +Z); keys move the eye and the target",
    "ROLLING_BALL": "Relative: the mouse rolls the scene about the target (a rolling ball)",
    "FLY": "Relative: move and turn in the camera's own frame",
    "MOUSELOOK": "Relative, first person: the mouse yaws about world up and pitches, never rolls",
}
MODE_ITEMS = [(m, m.replace("_", " ").title(), MODES.get(m, "")) for m in CONTROLLERS]
INPUTS = ("rotate", "translate", "mouse", "target", "radius")


class FIXED_FUNCTION_OT_navigate_step(bpy.types.Operator):
    """Move the scene camera by one increment of a navigation mode.

    Bad input changes nothing: NaN or Inf in any argument (Blender passes
    an Inf on as +-3.4e38), a rolling-ball radius that is not positive, or
    a step whose resulting pose is not finite is an ERROR and CANCELLED,
    with the camera's transform and stored navigation state (``ff_nav_*``)
    as they were.

    A camera whose rotation a constraint sets (Track To, Damped Track, Locked
    Track, Copy Rotation, Limit Rotation, Stretch To, Transformation to
    rotation) gets a WARNING and moves its location only; its rotation stays
    the constraint's.  One whose whole transform a constraint sets (Child Of,
    Copy Transforms, Armature, Follow Path with Follow Curve, ...) gets a
    WARNING and is left unchanged: CANCELLED.
    """

    bl_idname = "fixed_function.navigate_step"
    bl_label = "Navigation Step"
    bl_description = "Move the scene camera by one increment of a navigation mode"
    bl_options = {"REGISTER", "UNDO"}

    mode: bpy.props.EnumProperty(name="Mode", items=MODE_ITEMS, default="FLY",
                                 description="The navigation mode whose increment to apply")
    rotate: bpy.props.FloatVectorProperty(name="Rotate", size=3, subtype="EULER",
                                          description="Radians about the world axes (Rotate/Translate) "
                                                      "or the camera axes (Fly), X then Y then Z")
    translate: bpy.props.FloatVectorProperty(name="Translate", size=3, subtype="TRANSLATION",
                                             description="World axes (Rotate/Translate, the eye in Look At) "
                                                         "or camera axes (Fly, Mouselook)")
    mouse: bpy.props.FloatVectorProperty(name="Mouse", size=2, description="Mouse move in pixels, y up")
    target: bpy.props.FloatVectorProperty(name="Target", size=3, subtype="TRANSLATION",
                                          description="Moves the look-at point (Look At, Rolling Ball)")
    # No hard minimum: Blender would clamp a -Inf up to it before execute could refuse it.
    radius: bpy.props.FloatProperty(name="Ball Radius", default=300.0, soft_min=1e-3,
                                    description="Rolling-ball radius in pixels")

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        return True

    def refuse(self, message: str) -> set[str]:
        self.report({"ERROR"}, f"{message}: the camera is unchanged")
        return {"CANCELLED"}

    def execute(self, context):
        bad = [name for name in INPUTS if not representable(getattr(self, name))]
        if bad:
            return self.refuse(f"Navigation input {', '.join(bad)} is not finite (NaN or Inf)")
        if self.mode == "ROLLING_BALL" and self.radius <= 0.0:
            return self.refuse(f"Ball radius must be positive, not {self.radius:g}")
        camera = context.scene.camera
        override = navigation_state.rotation_override(camera)
        if override is not None and not override.keeps_location:
            self.report({"WARNING"}, override.message())
            return {"CANCELLED"}
        if override is not None:
            context.evaluated_depsgraph_get()  # matrix_world with the constraint's rotation, as it is now
        options = {"radius": self.radius} if self.mode == "ROLLING_BALL" else {}
        controller = controller_for(self.mode, **options)
        state = navigation_state.load(camera)
        motion = Motion(rotate=tuple(self.rotate), translate=tuple(self.translate),
                        mouse=tuple(self.mouse), target=tuple(self.target))
        matrix = controller.step(navigation_state.matrix_of(camera), motion, state)
        remembered = [v for v in (state.target, state.angles, state.position) if v is not None]
        if not representable(matrix) or not all(representable(v) for v in remembered):
            return self.refuse(f"The {self.mode.replace('_', ' ').title()} step gave a pose that is not finite")
        navigation_state.write(camera, matrix, state, location_only=override is not None)
        if override is not None:
            self.report({"WARNING"}, override.message())
        return {"FINISHED"}
