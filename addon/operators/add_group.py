"""``bpy.ops.fixed_function.add_group``: add one of the lighting node groups."""

import bpy

from ...nodes.groups import BUILDERS, ensure_group


#: What each group computes, for its tooltip.
GROUPS = {
    "FF Light Vector": "The direction and distance from the shading point to a light",
    "FF Attenuation": "GL's attenuation 1 / (kc + kl d + kq d^2), the denominator floored at 1e-6",
    "FF Spotlight": "GL's spot factor: cos^exponent inside the cone, 0 outside",
    "FF Lambert": "The diffuse term: colour times max(n.l, 0)",
    "FF Phong": "The Phong specular term: colour times (r.v)^n where n.l > 0",
    "FF Blinn-Phong": "The Blinn-Phong specular term: colour times (n.h)^n where n.l > 0",
}


class FIXED_FUNCTION_OT_add_group(bpy.types.Operator):
    """Add a fixed-function lighting node group"""

    bl_idname = "fixed_function.add_group"
    bl_label = "Add Fixed-Function Group"
    bl_options = {"REGISTER", "UNDO"}

    group: bpy.props.EnumProperty(name="Group", items=[(n, n, GROUPS.get(n, n)) for n in BUILDERS],
                                  description="The fixed-function node group to add")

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
