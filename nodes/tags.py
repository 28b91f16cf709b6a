"""Identity by tag: generated node groups and nodes carry hidden ID
properties saying what they are; names are for display only.

Properties whose names start with "_" are hidden from Blender's custom
property panels, so an artist does not meet them; any value found there is
tolerated (an unknown tag is simply not ours).
"""

from __future__ import annotations

import contextlib
import uuid

import bpy

TAG = "_ff_tag"             # str: what a generated group or node is
OWNER = "_ff_light"         # ID pointer: the light object a per-light group belongs to
UID = "_ff_uid"             # str: a per-light group's persistent id (its gate's key)
VERSION_PROP = "_ff_version"
NODES = "_ff_nodes"         # int: a generated group's node count as built (a gutted group is rebuilt)
HOLDER = "_ff_slot"         # str: on a material's generated node, the plan's holder of the numbers it carries
                            # ("L3", "Base"), or what the node is ("Texture", "Colour", "OSL")
ARTIST_OUTPUT = "_ff_artist_output"  # on the artist's output that was active before the generated one

#: Groups made by ``graph.new_group`` during a build: what a failed build
#: removes again.
created: list[bpy.types.NodeTree] = []

GENERATED = "generated"     # a node of a material's generated lighting
BUILDING = "building"       # a node of a rebuild not yet swapped in


def tag_of(item) -> str | None:
    value = item.get(TAG)
    return value if isinstance(value, str) else None


def is_generated(node: bpy.types.Node) -> bool:
    """A node of a material's generated lighting."""
    return tag_of(node) == GENERATED


def generated_nodes(tree: bpy.types.NodeTree) -> list[bpy.types.Node]:
    return [n for n in tree.nodes if is_generated(n)]


def owner_of(tree: bpy.types.NodeTree) -> bpy.types.ID | None:
    value = tree.get(OWNER)
    return value if isinstance(value, bpy.types.ID) else None


#: The group node that uses a group of each tree type.
GROUP_NODES = {"ShaderNodeTree": "ShaderNodeGroup", "GeometryNodeTree": "GeometryNodeGroup"}


class Groups:
    """The file's generated node groups of one tree type (the materials'
    shader groups, or the per-vertex Geometry Nodes groups) by (tag,
    owner), read once per sync.

    Linked groups are left out: they belong to their library and are
    never rebuilt here."""

    def __init__(self, tree_type: str = "ShaderNodeTree") -> None:
        self._group_node = GROUP_NODES[tree_type]
        self._by_key: dict[tuple, bpy.types.NodeTree] = {}
        self._all: list[bpy.types.NodeTree] = []  # every one, also those whose light was deleted
        self._intact: dict[int, bool] = {}
        uids: set[str] = set()
        for tree in bpy.data.node_groups:
            tag = tag_of(tree)
            if tag is None or tree.library is not None or tree.bl_idname != tree_type:
                continue
            self._all.append(tree)
            self._by_key.setdefault(self._key(tag, owner_of(tree)), tree)
            if tree.get(UID) in uids:  # a copy (duplicated or appended twice): a gate of its own
                tree[UID] = uuid.uuid4().hex
            uids.add(tree.get(UID))

    @staticmethod
    def _key(tag: str, owner: bpy.types.ID | None) -> tuple:
        return (tag, owner.as_pointer() if owner is not None else 0)

    def get(self, tag: str, owner: bpy.types.ID | None = None, version: int | None = None):
        """The group with this tag (and owner), if it is at ``version``."""
        tree = self._by_key.get(self._key(tag, owner))
        if tree is None or tree.get(VERSION_PROP) != version or not self.intact(tree):
            return None
        return tree

    def intact(self, tree: bpy.types.NodeTree) -> bool:
        """Whether a generated group still has the nodes it was built with,
        and so has every group it uses (checked once per sync)."""
        known = self._intact.get(tree.as_pointer())
        if known is not None:
            return known
        self._intact[tree.as_pointer()] = True  # a cycle cannot be built, but must not recurse forever
        ok = tree.get(NODES) == len(tree.nodes) and all(
            node.node_tree is not None and self.intact(node.node_tree)
            for node in tree.nodes if node.bl_idname == self._group_node)
        self._intact[tree.as_pointer()] = ok
        return ok

    def build(self, tag: str, version: int, make, owner: bpy.types.ID | None = None,
              valid=None) -> bpy.types.NodeTree:
        """The current group for ``tag`` (if ``valid(tree)``, when given),
        else ``make()``'s, adopted.  If ``make`` fails, whatever it created
        is removed and the group in use stays as it was."""
        tree = self.get(tag, owner, version)
        if tree is not None and (valid is None or valid(tree)):
            return tree
        start = len(created)
        try:
            tree = make()
        except Exception:
            for made in created[start:]:
                with contextlib.suppress(ReferenceError):
                    bpy.data.node_groups.remove(made)
            del created[start:]
            raise
        del created[start:]
        self.adopt(tree, tag, version, owner)
        return tree

    def adopt(self, tree: bpy.types.NodeTree, tag: str, version: int, owner: bpy.types.ID | None = None) -> None:
        """Tag a newly built group; an older one with the same tag is
        replaced everywhere it was used, then removed."""
        old = self._by_key.get(self._key(tag, owner))
        tree[TAG] = tag
        tree[VERSION_PROP] = version
        tree[NODES] = len(tree.nodes)
        self._intact[tree.as_pointer()] = True
        if owner is not None:
            tree[OWNER] = owner
        if not isinstance(tree.get(UID), str):
            tree[UID] = self.uid_for(tag, owner)
        if old is not None and old != tree:
            old.user_remap(tree)
            self._all.remove(old)
            bpy.data.node_groups.remove(old)
        self._by_key[self._key(tag, owner)] = tree
        self._all.append(tree)

    def uid_for(self, tag: str, owner: bpy.types.ID | None = None) -> str:
        """The persistent id a group for ``tag`` has or will have: kept
        from the group it replaces, so drivers keyed by it stay valid."""
        old = self._by_key.get(self._key(tag, owner))
        uid = old.get(UID) if old is not None else None
        return uid if isinstance(uid, str) else uuid.uuid4().hex

    def remove_unused(self) -> int:
        """Remove generated groups nothing uses any more (a deleted light,
        a 33rd light turning the chain sequential, a model switched)."""
        removed = 0
        while True:
            unused = [tree for tree in self._all if tree.users == 0]
            if not unused:
                return removed
            gone = {tree.as_pointer() for tree in unused}
            self._all = [t for t in self._all if t.as_pointer() not in gone]
            self._by_key = {k: t for k, t in self._by_key.items() if t.as_pointer() not in gone}
            for tree in unused:
                bpy.data.node_groups.remove(tree)
            removed += len(unused)
