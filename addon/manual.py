"""Where the manual is: each panel's help button and right-click > Online
Manual (``bpy.utils.register_manual_map``) open the page and section that
documents a setting or an operator.

The address is the manifest's ``website``, read here so that it is the one
place to change: a placeholder while the project has no site of its own.
Set it to wherever ``docs/manual/`` is served (a repository host's view of
that folder will do); the pages and sections below are relative to it.
"""

from __future__ import annotations

import functools
import tomllib
from pathlib import Path

import bpy

MANIFEST = Path(__file__).resolve().parent.parent / "blender_manifest.toml"

MATERIAL = "settings.md#material--fixed-function"
LIGHT = "settings.md#light--fixed-function"
SCENE = "settings.md#scene--fixed-function"
ADD_MENU = "settings.md#shader-editor--add--fixed-function"
NAVIGATION = "navigation.md"

#: What each setting and operator opens: Blender's lower-case RNA path
#: patterns (``bpy.types.<struct>.<property>``, ``bpy.ops.<module>.<name>``),
#: first match wins.
SECTIONS = (
    ("bpy.types.fixedfunctionmaterial.*", MATERIAL),
    ("bpy.types.fixedfunctionlight.*", LIGHT),
    ("bpy.types.fixedfunctionscene.*", SCENE),
    ("bpy.ops.fixed_function.sync", "settings.md#sync"),
    ("bpy.ops.fixed_function.apply_preset", "presets.md"),
    ("bpy.ops.fixed_function.add_group", ADD_MENU),
    ("bpy.ops.fixed_function.navigate_step", "navigation.md#from-a-script-navigate_step"),
    ("bpy.ops.fixed_function.navigate", NAVIGATION),
    ("bpy.ops.fixed_function.render_settings", "batch.md#render-settings"),
)


@functools.cache
def website() -> str:
    """The manifest's ``website``, ending in '/'."""
    with open(MANIFEST, "rb") as file:
        address = tomllib.load(file).get("website", "")
    return address if address.endswith("/") else address + "/"


def url(section: str) -> str:
    return website() + section


def manual_map() -> tuple[str, tuple[tuple[str, str], ...]]:
    return website(), SECTIONS


def help_button(layout, section: str) -> None:
    """A (?) button opening ``section`` of the manual."""
    layout.operator("wm.url_open", text="", icon="HELP", emboss=False).url = url(section)


def register() -> None:
    bpy.utils.register_manual_map(manual_map)


def unregister() -> None:
    bpy.utils.unregister_manual_map(manual_map)
