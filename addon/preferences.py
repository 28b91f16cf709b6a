"""Add-on preferences: the navigation keymap, editable like Blender's own."""

import bpy

from . import keymaps, manual

ADDON_PACKAGE = __package__.rpartition(".")[0]


class FixedFunctionPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    def draw(self, context):
        import rna_keymap_ui
        layout = self.layout
        row = layout.row()
        row.label(text="Navigation (3D Viewport; through the camera it moves the scene camera):")
        manual.help_button(row, manual.NAVIGATION)
        keyconfig = context.window_manager.keyconfigs.user
        for keymap, item in keymaps.entries():
            user_keymap = keyconfig.keymaps.get(keymap.name)
            user_item = next((i for i in user_keymap.keymap_items
                              if i.idname == item.idname and i.properties.mode == item.properties.mode), None) \
                if user_keymap else None
            if user_item is not None:
                rna_keymap_ui.draw_kmi([], keyconfig, user_keymap, user_item, layout, 0)
