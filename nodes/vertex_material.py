"""The material's side of per-vertex lighting (GL_SMOOTH, GL_FLAT): its
shader reads the colours the generated Geometry Nodes modifier
(``vertex_lighting``) stored on the corners, through the texture
environment per pixel.  The attribute names here are the contract
between the two sides."""

from __future__ import annotations

from dataclasses import replace

from ..core.lighting import MaterialKey, ShadeModel
from ..core.plan import MaterialProgram, reads_current_alpha
from ..core.sockets import S
from .emit import emit_outputs
from .graph import Graph, Number

FRONT = "ff_vertex_colour"
BACK = "ff_vertex_back"
#: The specular sums, apart, where GL_SEPARATE_SPECULAR_COLOR adds them after texturing.
FRONT_SPECULAR = "ff_vertex_specular"
BACK_SPECULAR = "ff_vertex_back_specular"


def shader_key(key: MaterialKey, shade_model: ShadeModel, separate: bool) -> MaterialKey:
    """The key of a vertex-lit material's shader tree: it reads colours, so
    only the shade model, two-sidedness, the texture and whether the
    specular sum is read apart shape it (no lights); clamping matters only
    after a texture (the corner colours are clamped already)."""
    return replace(key, model=f"VERTEX_{shade_model}", local_viewer=False,
                   clamp=key.clamp and (key.texture != "NONE" or separate), base=False, lights=(),
                   separate_specular=separate)


def emit_material(g: Graph, material: MaterialProgram, sources, gated, groups) -> None:
    """The shader of a vertex-lit material: the plan's FRAGMENT stage
    (``core.plan``) fed by the corner colour attribute (the back one on
    back faces with two-sided lighting, picked by Backfacing) and, where
    it is kept apart, the specular one; the texture environment per pixel.
    ``material`` is that stage's program, as the sync's plan hands it."""
    from .material import current_alpha, texture_call, viewer_feeds
    from .outputs import output_emission
    key = material.key
    fog = key.fog != "NONE"
    geometry = g.node("ShaderNodeNewGeometry", "Geometry") if key.two_sided or fog else None

    def read(front_name: str, back_name: str, label: str):
        front = g.node("ShaderNodeAttribute", label, attribute_type="GEOMETRY", attribute_name=front_name)
        colour = front.outputs["Color"]
        if key.two_sided and geometry is not None:
            back = g.node("ShaderNodeAttribute", label + " Back", attribute_type="GEOMETRY", attribute_name=back_name)
            difference = g.vmath("SUBTRACT", back.outputs["Color"], colour)
            colour = g.vmath("MULTIPLY_ADD", difference, geometry.outputs["Backfacing"], c=colour, name=label + " Side")
        return colour, front.outputs["Alpha"]

    feeds = {}
    feeds[S.VERTEX_COLOR], stored_alpha = read(FRONT, BACK, "Vertex Colour")
    if key.separate_specular:
        feeds[S.VERTEX_SPECULAR] = read(FRONT_SPECULAR, BACK_SPECULAR, "Vertex Specular")[0]
    program = material.program
    if reads_current_alpha(key):
        # GL_SMOOTH: the attribute's alpha at the fragment, interpolated as GL
        # interpolates it; GL_FLAT: the face's last corner's, which the
        # modifier stored in the colour's alpha (clamped there)
        flat_attribute = key.model == "VERTEX_FLAT" and key.colour_source != "OBJECT"
        feeds[S.CURRENT_ALPHA] = stored_alpha if flat_attribute else current_alpha(g, key.colour_source)
    for item in program.inputs:
        if item.number is not None:
            feeds[item.name] = Number(*item.number)
    if fog:  # the fog coordinate of the point itself: |z_eye| interpolates exactly
        feeds[S.POSITION] = geometry.outputs["Position"]  # type: ignore[union-attr]  # made for fog
        viewer_feeds(g, program, feeds)
    results = emit_outputs(g, program, feeds, texture_call(key, groups))
    output_emission(g, results[S.COLOR], passes=results.get(S.PASS), blend=key.blend,
                    alpha=results.get(S.FRAGMENT_ALPHA))
