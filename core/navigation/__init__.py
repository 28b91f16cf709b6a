"""Camera navigation, pure maths: no bpy import, so scripts, the modal
operator and the tests all drive the same controllers."""

from .controllers import CONTROLLERS, Motion, NavState, controller_for  # noqa: F401
