"""Where the manual is: each panel's help button, the preferences' link and
right-click > Online Manual (``bpy.utils.register_manual_map``) open the
page and section that documents a setting or an operator.

The project has no site: the manual ships inside the extension as HTML
(``manual/``, built from ``docs/manual/`` by ``make manual``) and opens from
where the extension is installed, as a ``file://`` address.  Sections are
named by their Markdown source (``settings.md#sync``, the address on a
repository host's view of ``docs/manual/`` too); each opens the HTML page
built from that source, whose anchors are the same.  Some desktops' openers
(``xdg-open``) drop a file address's ``#section``: the page then opens at
its top.
"""

from __future__ import annotations

from pathlib import Path

import bpy

#: The built manual, as the zip installs it beside ``addon/``.
HTML = Path(__file__).resolve().parent.parent / "manual"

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


def address() -> str:
    """The installed manual's address, ending in '/'."""
    return HTML.as_uri() + "/"


def page(section: str) -> str:
    """A section of a Markdown source (``settings.md#sync``) as the HTML
    page built from it (``settings.html#sync``)."""
    path, hash_sign, anchor = section.partition("#")
    return path.removesuffix(".md") + ".html" + hash_sign + anchor


def url(section: str) -> str:
    return address() + page(section)


def manual_map() -> tuple[str, tuple[tuple[str, str], ...]]:
    return address(), tuple((pattern, page(section)) for pattern, section in SECTIONS)


def help_button(layout, section: str) -> None:
    """A (?) button opening ``section`` of the manual."""
    layout.operator("wm.url_open", text="", icon="HELP", emboss=False).url = url(section)


def register() -> None:
    bpy.utils.register_manual_map(manual_map)


def unregister() -> None:
    bpy.utils.unregister_manual_map(manual_map)
