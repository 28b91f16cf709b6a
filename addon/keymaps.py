"""Keymap entries for the five navigation modes (3D View), editable in the
add-on's preferences."""

import bpy

# mode -> key, with Ctrl+Alt held
DEFAULT_KEYS = {"ROTATE_TRANSLATE": "ONE", "LOOKAT": "TWO", "ROLLING_BALL": "THREE", "FLY": "FOUR",
                "MOUSELOOK": "FIVE"}

_entries: list = []


def register() -> None:
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is None:  # background mode has no add-on keyconfig
        return
    keymap = keyconfig.keymaps.new(name="3D View", space_type="VIEW_3D")
    for mode, key in DEFAULT_KEYS.items():
        item = keymap.keymap_items.new("fixed_function.navigate", key, "PRESS", ctrl=True, alt=True)
        item.properties.mode = mode
        _entries.append((keymap, item))


def unregister() -> None:
    for keymap, item in _entries:
        keymap.keymap_items.remove(item)
    _entries.clear()


def entries() -> list:
    return list(_entries)
