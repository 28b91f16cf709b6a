"""Nodes per light, by kind: what Cycles' SVM interprets for every pixel.

    python bench/nodes.py [--out bench/results/nodes.md]

Builds one shiny Blinn-Phong material (ambient, attenuation) lit by one
light of each kind and counts, after group flattening, the nodes each
light adds (inside its per-light group and the groups it uses) and the
nodes every light shares (geometry, normal, view, base, output).  Group
input/output nodes, frames and group nodes themselves are not counted:
Cycles flattens groups away.
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402

SKIP = {"NodeGroupInput", "NodeGroupOutput", "NodeFrame", "ShaderNodeGroup", "NodeReroute"}


def _kind(node) -> str:
    op = getattr(node, "operation", None)
    name = node.bl_idname.replace("ShaderNode", "")
    return f"{name} {op}" if op else name


def _constant(node, known: dict) -> bool:
    """Whether a node's inputs are all unlinked or fed by constant nodes in
    its own tree (the driven light matrix and what follows from it alone):
    Cycles folds those once per render, so they cost nothing per pixel."""
    if node.name not in known:
        known[node.name] = False
        known[node.name] = node.bl_idname not in SKIP | {"ShaderNodeNewGeometry", "ShaderNodeVectorTransform"} and \
            all(_constant(link.from_node, known) for s in node.inputs for link in s.links)
    return known[node.name]


def count(nodes, into: collections.Counter) -> None:
    known: dict = {}
    for node in nodes:
        if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None:
            count(node.node_tree.nodes, into)
        elif node.bl_idname not in SKIP:
            into[_kind(node) + (" (folded)" if _constant(node, known) else "")] += 1


def measure() -> dict[str, collections.Counter]:
    import bpy
    from devtools import scenes
    from bl_ext.user_default.fixed_function.nodes.material import is_generated, light_nodes
    out = {}
    for kind in ("POINT", "SPOT", "SUN"):
        scene = harness.new_scene()
        scenes.add_camera(scene)
        mat = scenes.ff_material("M", specular=(0.8, 0.8, 0.8), shininess=32.0)
        scenes.add_sphere(scene, mat, segments=8, rings=4)
        scenes.add_light(scene, kind, quadratic_attenuation=0.05, ambient=(0.05, 0.05, 0.05),
                         spot_size=math.radians(60) if kind == "SPOT" else None)
        harness.configure_exact_render(scene, 8, 8)
        scene.fixed_function.cull_threshold = 0.0
        bpy.ops.fixed_function.sync()
        lights = light_nodes(mat)
        per_light, shared = collections.Counter(), collections.Counter()
        count(lights, per_light)
        count([n for n in mat.node_tree.nodes if is_generated(n) and n not in lights], shared)
        out[kind] = per_light
        out.setdefault("shared", shared)
    return out


def markdown(counts: dict[str, collections.Counter]) -> str:
    kinds = sorted(set().union(*counts.values()))
    columns = ["POINT", "SPOT", "SUN", "shared"]
    lines = ["| node | " + " | ".join(c.lower() for c in columns) + " |", "| --- |" + " --- |" * len(columns)]
    for k in kinds:
        lines.append(f"| {k} | " + " | ".join(str(counts[c][k] or "") for c in columns) + " |")
    lines.append("| **per pixel** | " + " | ".join(
        f"**{sum(v for k, v in counts[c].items() if 'folded' not in k)}**" for c in columns) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)
    harness.load_extension(Path(tempfile.mkdtemp(prefix="ff-nodes-")))
    table = markdown(measure())
    if args.out is not None:
        args.out.write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
