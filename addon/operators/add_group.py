"""``bpy.ops.fixed_function.add_group``: add one of the lighting node groups."""

import bpy

from ...nodes.groups import BUILDERS, ensure_group


class FIXED_FUNCTION_OT_add_group(bpy.types.Operator):
    """Add a fixed-function lighting node group"""

    bl_idname = "fixed_function.add_group"
    bl_label = "Add Fixed-Function Group"
    bl_options = {"REGISTER", "UNDO"}

    group: bpy.props.EnumProperty(name="Group", items=[(n, n, "") for n in BUILDERS])

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return space is not None and space.type == "NODE_EDITOR" and space.tree_type == "ShaderNodeTree" \
            and space.edit_tree is not None and space.edit_tree.is_editable

    def invoke(self, context, event):
        self.execute(context)
        bpy.ops.node.translate_attach_remove_on_cancel("INVOKE_DEFAULT")
        return {"FINISHED"}

    def execute(self, context):
        space = context.space_data
        tree = space.edit_tree
        for node in tree.nodes:
            node.select = False
        node = tree.nodes.new("ShaderNodeGroup")
        node.node_tree = ensure_group(self.group)
        node.location = space.cursor_location
        node.select = True
        tree.nodes.active = node
        return {"FINISHED"}
