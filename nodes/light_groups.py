"""One lighting group per light *signature*, generated once and shared.

Mesa's fixed-function vertex program generates code per state key and
caches it; here the signature of a lit term (light kind, which terms,
model) selects a node group built from the reusable FF groups.  A material
then holds one group node per light, chained: each adds its light's
contribution to the colour it receives.  Small material trees keep sync
fast, since Blender's per-node cost grows with the size of the tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from ..core.lighting import LightKey
from .graph import new_group
from .groups import VERSION, VERSION_PROP, ensure_group

V, F, C = "NodeSocketVector", "NodeSocketFloat", "NodeSocketColor"
BLACK = (0.0, 0.0, 0.0, 1.0)
SPECULAR_GROUPS = {"PHONG": "FF Phong", "BLINN_PHONG": "FF Blinn-Phong"}


@dataclass(frozen=True)
class Signature:
    positional: bool
    spot: bool
    attenuation: bool
    ambient: bool
    diffuse: bool
    specular: bool
    model: str  # specular model, or "" without specular

    @classmethod
    def of(cls, light: LightKey, model: str) -> "Signature":
        return cls(positional=light.kind != "DIRECTIONAL", spot=light.kind == "SPOT",
                   attenuation=light.attenuation, ambient=light.ambient, diffuse=light.diffuse,
                   specular=light.specular, model=model if light.specular else "")

    @property
    def name(self) -> str:
        parts = ["Point" if self.positional else "Sun"]
        parts += [tag for tag, on in (("Spot", self.spot), ("Att", self.attenuation), ("A", self.ambient),
                                      ("D", self.diffuse)) if on]
        if self.specular:
            parts.append("S-" + {"PHONG": "Phong", "BLINN_PHONG": "Blinn"}[self.model])
        return "FF Light " + " ".join(parts)

    def inputs(self) -> list[tuple[str, str, object]]:
        sockets = [("Color", C, BLACK)]
        sockets.append(("Position", V, None) if self.positional else ("To Light", V, None))
        if self.spot:
            sockets += [("Spot Direction", V, None), ("Cos Cutoff", F, 0.0), ("Exponent", F, 0.0)]
        if self.attenuation:
            sockets += [("Constant", F, 1.0), ("Linear", F, 0.0), ("Quadratic", F, 0.0)]
        if self.positional:
            sockets.append(("Light Position", V, None))
        if self.diffuse or self.specular:
            sockets.append(("Normal", V, None))
        if self.specular:
            sockets += [("View", V, None), ("Shininess", F, 0.0), ("Specular", C, BLACK)]
        if self.diffuse:
            sockets.append(("Diffuse", C, BLACK))
        if self.ambient:
            sockets.append(("Ambient", C, BLACK))
        return sockets


def ensure_light_group(signature: Signature) -> bpy.types.NodeTree:
    tree = bpy.data.node_groups.get(signature.name)
    if tree is not None and tree.get(VERSION_PROP) == VERSION:
        return tree
    tree, g, gi, go = new_group(signature.name, signature.inputs(), [("Color", C)], tree)
    i = gi.outputs
    if signature.positional:
        vec = g.group(ensure_group("FF Light Vector"), "Vector",
                      **{"Position": i["Position"], "Light Position": i["Light Position"]})
        direction, distance = vec.outputs["Direction"], vec.outputs["Distance"]
    else:
        direction, distance = i["To Light"], None
    terms = None
    if signature.diffuse:
        terms = g.group(ensure_group("FF Lambert"), "Lambert", Normal=i["Normal"], Direction=direction,
                        Color=i["Diffuse"]).outputs["Color"]
    if signature.specular:
        spec = g.group(ensure_group(SPECULAR_GROUPS[signature.model]), "Specular", Normal=i["Normal"],
                       Direction=direction, View=i["View"], Shininess=i["Shininess"],
                       Color=i["Specular"]).outputs["Color"]
        terms = spec if terms is None else g.vmath("ADD", terms, spec)
    if signature.ambient:
        terms = i["Ambient"] if terms is None else g.vmath("ADD", terms, i["Ambient"])
    factor = None
    if signature.attenuation:
        factor = g.group(ensure_group("FF Attenuation"), "Attenuation", Distance=distance,
                         Constant=i["Constant"], Linear=i["Linear"], Quadratic=i["Quadratic"]).outputs["Factor"]
    if signature.spot:
        spot = g.group(ensure_group("FF Spotlight"), "Spot", Direction=direction,
                       **{"Spot Direction": i["Spot Direction"], "Cos Cutoff": i["Cos Cutoff"],
                          "Exponent": i["Exponent"]}).outputs["Factor"]
        factor = spot if factor is None else g.math("MULTIPLY", factor, spot)
    if factor is not None:
        terms = g.vmath("SCALE", terms, scale=factor)
    g.feed(go.inputs["Color"], g.vmath("ADD", i["Color"], terms))
    tree.name = signature.name
    tree[VERSION_PROP] = VERSION
    return tree
