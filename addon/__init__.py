"""Blender side of Fixed Function: classes registered in order, unregistered
in reverse."""

import bpy

from . import cli, engine, handlers, keymaps, manual, panels, properties
from .operators.add_group import FIXED_FUNCTION_OT_add_group
from .operators.apply_preset import FIXED_FUNCTION_OT_apply_preset
from .operators.navigate import FIXED_FUNCTION_OT_navigate
from .operators.navigate_step import FIXED_FUNCTION_OT_navigate_step
from .operators.render_settings import FIXED_FUNCTION_OT_render_settings
from .operators.sync import FIXED_FUNCTION_OT_sync
from .preferences import FixedFunctionPreferences

classes = (
    *properties.classes,
    FIXED_FUNCTION_OT_sync,
    FIXED_FUNCTION_OT_add_group,
    FIXED_FUNCTION_OT_apply_preset,
    FIXED_FUNCTION_OT_navigate_step,
    FIXED_FUNCTION_OT_navigate,
    FIXED_FUNCTION_OT_render_settings,
    *panels.classes,
    *engine.classes,
    FixedFunctionPreferences,
)

ADD_MENUS = ("NODE_MT_add",)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register()
    engine.register()
    for menu in ADD_MENUS:
        getattr(bpy.types, menu).append(panels.draw_add_menu)
    handlers.register()
    keymaps.register()
    cli.register()
    manual.register()


def unregister() -> None:
    manual.unregister()
    cli.unregister()
    keymaps.unregister()
    handlers.unregister()
    for menu in ADD_MENUS:
        getattr(bpy.types, menu).remove(panels.draw_add_menu)
    engine.unregister()
    properties.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
