"""The render engine's programs: vertex and fragment GLSL from the plan.

A rasteriser lights where OpenGL 2.1 lit: per vertex (GL_SMOOTH: the
vertex colours interpolated, GL_FLAT: each face the colour of its last
corner), or, as this project's PIXEL shade model asks, per fragment.  For
each it writes the plan's stages (``core.plan``) through ``core.codegen``:
SHADE in the fragment shader, or VERTEX (and VERTEX_SPECULAR, the specular
sum kept apart) in the vertex shader and FRAGMENT after interpolation.
The program holds only what its key needs, as Mesa's fixed-function
vertex programs do, and reads every number from uniform blocks, so an
edit or a keyframe changes numbers, never the program.

Three blocks: the *frame* (view and projection, the viewer), the *object*
(its matrices, its colour, whether its transform mirrors) and the
*material* (``core.uniforms``: the plan's number and frame inputs).  The
texture is sampled by hand (``texelFetch``) with Cycles' own conventions
for its interpolation and extension, so an image reads the same here as in
the node path.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Mapping

from .codegen import GLSL, GLSL_PRELUDE, emit
from .lighting import MaterialKey
from .plan import (FRAGMENT, SHADE, SIDES, VERTEX, VERTEX_SPECULAR, MaterialProgram, material_program,
                   structural_key)
from .sockets import S
from .uniforms import MAX_SLOTS, UniformLayout, layout

SHADINGS = ("PIXEL", "SMOOTH", "FLAT")
INTERPOLATIONS = ("CLOSEST", "LINEAR", "CUBIC")
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")

#: Vertex attributes, by name: what ``core.streams`` fills.
POSITION, NORMAL, COLOUR, UV = "ff_position", "ff_normal", "ff_colour", "ff_uv"
#: GL_FLAT: what the face's last corner lights with, on every corner of the face.
LIGHT_POSITION, LIGHT_NORMAL, LIGHT_COLOUR = "ff_light_position", "ff_light_normal", "ff_light_colour"

#: The blocks: GLSL struct names and the instance names the sources read.
FRAME_BLOCK, OBJECT_BLOCK, MATERIAL_BLOCK = ("FFFrame", "ff_frame"), ("FFObject", "ff_object"), \
    ("FFMaterial", "ff_material")
FRAME_STRUCT = "struct FFFrame { mat4 view_projection; mat4 view; vec4 eye; vec4 view_axis; };"
#: An object's ``facing``: x -1 where its transform mirrors, y 1 where it is a holdout.
OBJECT_STRUCT = "struct FFObject { mat4 model; mat4 normal_matrix; vec4 colour; vec4 facing; };"
SAMPLER = "ff_image"
#: Fragment outputs: the colour, and the depth along the view axis (Blender's Depth pass).
COLOUR_OUT, DEPTH_OUT = "ff_out_colour", "ff_out_depth"
#: A blended program's second output instead (depth peeling): the
#: accumulation's colour in ``COLOUR_OUT`` (alpha 1: the pass that counts a
#: pixel's layers adds them up) and its opacity 1 - T in ``OPACITY_OUT``
#: (alpha: the layers it holds).
OPACITY_OUT = "ff_out_opacity"
#: A blended program's textures: the opaque surfaces' depth (a fragment
#: behind it is hidden), the layer peeled before (a fragment at or in front
#: of it is peeled already), and the accumulation of the layers in front
#: (colour and opacity).
OPAQUE_DEPTH, PEELED_DEPTH = "ff_opaque_depth", "ff_peeled_depth"
ACCUMULATED, ACCUMULATED_OPACITY = "ff_accumulated", "ff_accumulated_opacity"
BLENDED_SAMPLERS = (OPAQUE_DEPTH, PEELED_DEPTH, ACCUMULATED, ACCUMULATED_OPACITY)
#: Cycles' depth where a pixel sees nothing (the background, a holdout).
NO_DEPTH = 1e10
UV_VARYING = "v_uv"
#: The face's front as Blender has it, whatever the transform (a mirroring
#: one turns the winding the rasteriser sees).
FACING = f"(gl_FrontFacing != ({OBJECT_BLOCK[1]}.facing.x < 0.0))"
#: The object is a holdout (``facing.y`` 1): transparent black where it shows.
HOLDOUT = f"({OBJECT_BLOCK[1]}.facing.y > 0.5)"


@dataclass(frozen=True)
class TextureKey:
    """How the image is read (Cycles' Image Texture settings), and which of
    the texture inputs it feeds: Texture Alpha its alpha (``alpha``),
    Texture Color its colour (``colour``); an input it does not feed keeps
    its default (white, opaque).  ``srgb``: the texels are sRGB bytes as
    stored, interpolated as they are and the result converted to linear
    (Cycles' compress-as-sRGB byte images), not each texel first.
    ``unassociate``: the texels hold colour times alpha, and the sample's
    colour is divided by its alpha (unless 0 or 1) before that conversion,
    as Cycles does where the Alpha output is read (``kernel/svm/image.h``)."""

    interpolation: str = "LINEAR"
    extension: str = "REPEAT"
    alpha: bool = False
    colour: bool = True
    srgb: bool = False
    unassociate: bool = False


@dataclass(frozen=True)
class DrawKey:
    """What a program depends on: the material's structural key, where it
    is lit, whether the vertex specular sum is kept apart (separate
    specular per vertex), where the current colour comes from ("",
    "ATTRIBUTE", "OBJECT") and the texture it samples (None: none, or one
    the engine cannot draw: the texture inputs keep their defaults, white
    and opaque)."""

    material: MaterialKey
    shading: str = "PIXEL"
    separate: bool = False
    colour: str = ""
    texture: TextureKey | None = None

    @staticmethod
    def of(key: MaterialKey, shading: str, separate: bool = False, texture: TextureKey | None = None) -> "DrawKey":
        """The draw key of a material with state key ``key`` (light
        identities dropped: ``plan.structural_key``)."""
        if shading not in SHADINGS:
            raise ValueError(f"unknown shading {shading!r}")
        structural = structural_key(key)
        return DrawKey(structural, shading, separate and shading != "PIXEL", structural.colour_source,
                       texture if key.texture != "NONE" else None)


@dataclass(frozen=True)
class ProgramSource:
    """A program as GLSL: its vertex attributes, the values it hands from
    vertex to fragment (name, type, "smooth" or "flat"), the material
    block's layout, and the two stages' sources (declarations and main,
    the blocks and interfaces declared by whoever compiles it)."""

    key: DrawKey
    attributes: tuple[tuple[str, str], ...]
    varyings: tuple[tuple[str, str, str], ...]
    layout: UniformLayout
    vertex: str
    fragment: str
    #: the plan's programs it runs, whose light calls name the lights' slots
    stages: tuple[MaterialProgram, ...]

    @property
    def samples_texture(self) -> bool:
        return self.key.texture is not None

    @property
    def blended(self) -> bool:
        """The program draws a blended layer (depth peeling's outputs)."""
        return self.key.material.blend != "OPAQUE"

    @property
    def material_struct(self) -> str:
        return f"struct FFMaterial {{ vec4 v[{max(self.layout.slots, 1)}]; }};"


class TooManyNumbers(ValueError):
    """The material's numbers do not fit one uniform block."""


def stages(key: DrawKey, sides: int) -> tuple[MaterialProgram, ...]:
    """The plan's programs a draw key runs: SHADE per pixel; per vertex
    VERTEX (and VERTEX_SPECULAR when kept apart) then FRAGMENT."""
    material = key.material
    if key.shading == "PIXEL":
        return (material_program(material, SHADE),)
    lit = replace(material, separate_specular=key.separate)
    programs = [material_program(lit, VERTEX, sides=sides)]
    if key.separate:
        programs.append(material_program(lit, VERTEX_SPECULAR, sides=sides))
    programs.append(material_program(lit, FRAGMENT))
    return tuple(programs)


def number_inputs(programs) -> list:
    """The number and frame inputs of ``programs``: what the material block holds."""
    return [item for program in programs for item in program.program.inputs if item.role in ("number", "frame")]


def fitting_lights(key: MaterialKey, shading: str, separate: bool = False) -> int:
    """How many of ``key``'s lights (from the first) one program holds:
    all of them, unless their numbers exceed one uniform block.  What a
    renderer keeps of a material lit by more (the lights are sorted by
    name, so which ones is defined)."""
    return _fitting(structural_key(key), shading, separate)


@lru_cache(maxsize=1024)
def _fitting(key: MaterialKey, shading: str, separate: bool) -> int:
    def fits(count: int) -> bool:
        trial = DrawKey.of(replace(key, lights=key.lights[:count]), shading, separate)
        return layout(number_inputs(stages(trial, 2 if key.two_sided else 1))).slots <= MAX_SLOTS
    if fits(len(key.lights)):
        return len(key.lights)
    low, high = 0, len(key.lights)  # fits(low), not fits(high)
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (middle, high) if fits(middle) else (low, middle)
    return low


def program_source(key: DrawKey) -> ProgramSource:
    """The GLSL of ``key``; :class:`TooManyNumbers` if its numbers exceed
    one uniform block (``uniforms.MAX_SLOTS``)."""
    sides = 2 if key.material.two_sided else 1
    programs = stages(key, sides)
    block = layout(number_inputs(programs))
    if block.slots > MAX_SLOTS:
        raise TooManyNumbers(f"{block.slots} uniform slots, one block holds {MAX_SLOTS}")
    numbers = {item.name: block.expression(item.name, MATERIAL_BLOCK[1] + ".v") for item in number_inputs(programs)}
    if key.shading == "PIXEL":
        return _per_pixel(key, programs[0], block, numbers)
    return _per_vertex(key, programs, block, numbers, sides)


def _viewer() -> dict[str, str]:
    return {S.EYE: f"{FRAME_BLOCK[1]}.eye.xyz", S.VIEW_AXIS: f"{FRAME_BLOCK[1]}.view_axis.xyz"}


def _current_colour(key: DrawKey, varying: str) -> str:
    """glColor, clamped to [0, 1] (a NaN channel reads 1) where it is read."""
    source = f"{OBJECT_BLOCK[1]}.colour.rgb" if key.colour == "OBJECT" else f"{varying}.rgb"
    return f"ff_clamp01({source})"


def _current_alpha(key: DrawKey, varying: str) -> str:
    """glColor's alpha, clamped to [0, 1] (a NaN reads 1)."""
    return f"ff_clamp01({OBJECT_BLOCK[1]}.colour.a)" if key.colour == "OBJECT" else f"ff_clamp01({varying})"


def _texture(key: DrawKey, attributes: list, varyings: list, vertex: list[str]) -> tuple[list[str], dict[str, str]]:
    """The texture's fragment lines and feeds (:func:`_texture_feeds`), with
    the UV attribute and its varying added to the vertex shader where the
    key has a texture."""
    lines, feeds = _texture_feeds(key)
    if lines:
        attributes.append((UV, "vec2"))
        varyings.append((UV_VARYING, "vec2", "smooth"))
        vertex.append(f"    {UV_VARYING} = {UV};")
    return lines, feeds


def _texture_feeds(key: DrawKey) -> tuple[list[str], dict[str, str]]:
    if key.texture is None:
        return [], {}
    feeds = {}
    if key.texture.colour:
        feeds[S.TEXTURE_COLOR] = "ff_texel.rgb"
    if key.texture.alpha:
        feeds[S.TEXTURE_ALPHA] = "ff_texel.a"
    sample = f"ff_sample({UV_VARYING})"
    if key.texture.unassociate:
        sample = f"ff_unassociate({sample})"
    if key.texture.srgb:
        sample = f"ff_srgb_to_linear({sample})"
    return [f"    vec4 ff_texel = {sample};"], feeds


def _vertex_common(lit_at: str) -> list[str]:
    """The corner's clip position and depth, and ``ff_world``, the world
    position of ``lit_at`` (the corner itself, or the face's last corner
    for GL_FLAT)."""
    model, frame = OBJECT_BLOCK[1] + ".model", FRAME_BLOCK[1]
    lines = [f"    vec4 ff_raster = {model} * vec4({POSITION}, 1.0);",
             f"    v_depth = -({frame}.view * ff_raster).z;",
             f"    gl_Position = {frame}.view_projection * ff_raster;"]
    if lit_at == POSITION:
        return lines + ["    vec4 ff_world = ff_raster;"]
    return lines + [f"    vec4 ff_world = {model} * vec4({lit_at}, 1.0);"]


def _world_normal(normal: str) -> str:
    return f"ff_normalize(mat3({OBJECT_BLOCK[1]}.normal_matrix) * {normal})"


#: GL's blend (GL 2.1 section 4.1.8) of the fragment's colour c and alpha a
#: over what is behind, D, as E + T D: (E, 1 - T) by blend.
BLEND_TERMS = {"ALPHA": ("ff_a * ff_c", "vec3(ff_a)"), "ADD": ("ff_c", "vec3(0.0)"),
               "MULTIPLY": ("vec3(0.0)", "vec3(1.0) - ff_c"), "PREMULTIPLIED": ("ff_c", "vec3(ff_a)")}


def _fragment_end(outputs: Mapping[str, str], blend: str = "OPAQUE") -> list[str]:
    """The colour and depth written, after the alpha test's discard where
    the program has one (GL discards a fragment that fails it); for a
    holdout (``HOLDOUT``) transparent black and no depth, as Cycles writes
    it.  A blended program (:func:`_blended_end`) writes its layer."""
    test = [f"    if ({outputs[S.PASS]} == 0.0) discard;"] if S.PASS in outputs else []
    if blend != "OPAQUE":
        return test + _blended_end(outputs, blend)
    return test + [f"    {COLOUR_OUT} = {HOLDOUT} ? vec4(0.0) : vec4({outputs[S.COLOR]}, 1.0);",
                   f"    {DEPTH_OUT} = {HOLDOUT} ? {NO_DEPTH:.1e} : v_depth;"]


def _peel_window(key: DrawKey) -> list[str]:
    """A blended program's first lines (before any lighting is computed):
    the fragment is drawn only between the opaque surfaces' depth (at it
    included: GL's LEQUAL draws a blended surface on an opaque one) and the
    layer peeled before (strictly behind it)."""
    if key.material.blend == "OPAQUE":
        return []
    return ["    ivec2 ff_pixel = ivec2(gl_FragCoord.xy);",
            f"    if (gl_FragCoord.z > texelFetch({OPAQUE_DEPTH}, ff_pixel, 0).r "
            f"|| gl_FragCoord.z <= texelFetch({PEELED_DEPTH}, ff_pixel, 0).r) discard;"]


def _blended_end(outputs: Mapping[str, str], blend: str) -> list[str]:
    """One layer of depth peeling (within :func:`_peel_window`): the
    fragment's blend's E and T (``BLEND_TERMS``) go "under" the
    accumulation of the layers in front (C, 1 - T_acc, and the layers it
    holds): it writes C + T_acc E (alpha 1, to be counted) and 1 - T_acc T
    with one layer more.  The depth test keeps the nearest fragment's.  A
    holdout object is never drawn by this program (``engine.scene`` gives
    it the material's opaque program)."""
    emitted, opacity = BLEND_TERMS[blend]
    alpha = outputs.get(S.FRAGMENT_ALPHA, "1.0")
    return [f"    vec3 ff_c = {outputs[S.COLOR]};",
            f"    float ff_a = {alpha};",
            f"    vec4 ff_behind = texelFetch({ACCUMULATED_OPACITY}, ff_pixel, 0);",
            "    vec3 ff_kept = vec3(1.0) - ff_behind.rgb;",
            f"    {COLOUR_OUT} = vec4(texelFetch({ACCUMULATED}, ff_pixel, 0).rgb + ff_kept * ({emitted}), 1.0);",
            f"    {OPACITY_OUT} = vec4(vec3(1.0) - ff_kept * (vec3(1.0) - ({opacity})), ff_behind.a + 1.0);"]


def _per_pixel(key: DrawKey, program: MaterialProgram, block: UniformLayout,
               numbers: Mapping[str, str]) -> ProgramSource:
    attributes = [(POSITION, "vec3"), (NORMAL, "vec3")]
    varyings = [("v_position", "vec3", "smooth"), ("v_normal", "vec3", "smooth"), ("v_depth", "float", "smooth")]
    vertex = _vertex_common(POSITION) + ["    v_position = ff_world.xyz;",
                                              f"    v_normal = {_world_normal(NORMAL)};"]
    feeds = {**numbers, **_viewer(), S.POSITION: "v_position", S.NORMAL: "ff_n"}
    if key.colour:
        if key.colour == "ATTRIBUTE":
            attributes.append((COLOUR, "vec4"))
            varyings.append(("v_colour", "vec4", "smooth"))
            vertex.append(f"    v_colour = {COLOUR};")
        feeds[S.CURRENT_COLOR] = _current_colour(key, "v_colour")
        feeds[S.CURRENT_ALPHA] = _current_alpha(key, "v_colour.a")
    texture_lines, texture_feeds = _texture(key, attributes, varyings, vertex)
    feeds.update(texture_feeds)
    normal = "    vec3 ff_n = ff_normalize(v_normal);"
    if key.material.two_sided:  # GL lights a back face with the flipped normal
        normal = f"    vec3 ff_n = {FACING} ? ff_normalize(v_normal) : -ff_normalize(v_normal);"
    lines, outputs = emit(GLSL, program.program, _only(program, feeds))
    fragment = [*_peel_window(key), normal, *texture_lines, *lines, *_fragment_end(outputs, key.material.blend)]
    return ProgramSource(key, tuple(attributes), tuple(varyings), block, GLSL_PRELUDE + "\n" + _main(vertex),
                         _prelude(key) + _main(fragment), (program,))


def _per_vertex(key: DrawKey, programs, block: UniformLayout, numbers: Mapping[str, str],
                sides: int) -> ProgramSource:
    flat = key.shading == "FLAT"
    position, normal, colour = (LIGHT_POSITION, LIGHT_NORMAL, LIGHT_COLOUR) if flat else (POSITION, NORMAL, COLOUR)
    attributes = [(POSITION, "vec3")] + ([(LIGHT_POSITION, "vec3")] if flat else []) + [(normal, "vec3")]
    qualifier = "flat" if flat else "smooth"
    varyings = [("v_depth", "float", "smooth")]
    vertex = _vertex_common(position) + [f"    vec3 ff_n = {_world_normal(normal)};"]
    feeds = {**numbers, **_viewer(), S.POSITION: "ff_world.xyz", S.NORMAL: "ff_n"}
    if key.colour:
        if key.colour == "ATTRIBUTE":
            attributes.append((colour, "vec4"))
        feeds[S.CURRENT_COLOR] = _current_colour(key, colour)
    names = {"front": ("v_front", "v_back"), "specular": ("v_front_specular", "v_back_specular")}
    for program, (front, back) in zip(programs[:-1], names.values()):
        lines, outputs = emit(GLSL, program.program, _only(program, feeds), prefix=f"{front}_")
        vertex += lines
        for name, side in zip((front, back)[:sides], SIDES):
            varyings.append((name, "vec3", qualifier))
            vertex.append(f"    {name} = {outputs[side]};")
    fragment_feeds = {**numbers}
    if key.material.fog != "NONE":  # the fragment's own fog coordinate: |z_eye| interpolates exactly
        varyings.append(("v_position", "vec3", "smooth"))
        vertex.append("    v_position = ff_raster.xyz;")
        fragment_feeds.update({**_viewer(), S.POSITION: "v_position"})
    if key.colour and any(item.name == S.CURRENT_ALPHA for item in programs[-1].program.inputs):
        if key.colour == "ATTRIBUTE":  # glColor's alpha, per corner (GL_FLAT: the face's last)
            varyings.append(("v_alpha", "float", qualifier))
            vertex.append(f"    v_alpha = {colour}.a;")
        fragment_feeds[S.CURRENT_ALPHA] = _current_alpha(key, "v_alpha")
    fragment = _peel_window(key)
    for stage, (front, back) in zip((S.VERTEX_COLOR, S.VERTEX_SPECULAR), names.values()):
        if stage == S.VERTEX_SPECULAR and not key.separate:
            continue
        value = f"({FACING} ? {front} : {back})" if sides == 2 else front
        fragment.append(f"    vec3 ff_{stage.lower().replace(' ', '_')} = {value};")
        fragment_feeds[stage] = f"ff_{stage.lower().replace(' ', '_')}"
    texture_lines, texture_feeds = _texture(key, attributes, varyings, vertex)
    fragment_feeds.update(texture_feeds)
    last = programs[-1]
    lines, outputs = emit(GLSL, last.program, _only(last, fragment_feeds))
    fragment += texture_lines + lines + _fragment_end(outputs, key.material.blend)
    return ProgramSource(key, tuple(attributes), tuple(varyings), block, GLSL_PRELUDE + "\n" + _main(vertex),
                         _prelude(key) + _main(fragment), tuple(programs))


def _only(program: MaterialProgram, feeds: Mapping[str, str]) -> dict[str, str]:
    """The feeds ``program`` reads (every input it has without a default
    must be among them)."""
    return {item.name: feeds[item.name] for item in program.program.inputs if item.name in feeds}


def _main(lines: list[str]) -> str:
    return "void main()\n{\n" + "\n".join(lines) + "\n}\n"


def _prelude(key: DrawKey) -> str:
    return GLSL_PRELUDE + "\n" + (texture_functions(key.texture) if key.texture is not None else "")


def texture_functions(texture: TextureKey) -> str:
    """``vec4 ff_sample(vec2 uv)``: the image at ``uv`` as Cycles reads an
    Image Texture (``kernel/device/cpu/image.h``): CLOSEST the texel under
    the point, LINEAR the four around it (x w - 0.5), CUBIC the sixteen
    around it with cubic B-spline weights; outside the image REPEAT wraps,
    EXTEND clamps to the edge, CLIP reads transparent black (the closest
    texel only past [0, 1]) and MIRROR reflects."""
    if texture.interpolation not in INTERPOLATIONS or texture.extension not in EXTENSIONS:
        raise ValueError(f"unknown texture settings {texture}")
    wrap = {  # GLSL's % is undefined for negative operands: floor division instead
        "REPEAT": "ivec2 ff_wrap(ivec2 p, ivec2 size) { return p - size * ivec2(floor(vec2(p) / vec2(size))); }",
        "EXTEND": "ivec2 ff_wrap(ivec2 p, ivec2 size) { return clamp(p, ivec2(0), size - 1); }",
        "CLIP": "ivec2 ff_wrap(ivec2 p, ivec2 size) { return p; }",
        "MIRROR": ("int ff_mirror(int p, int size) { int m = abs(p + (p < 0 ? 1 : 0)) % (2 * size); "
                   "return m >= size ? 2 * size - m - 1 : m; }\n"
                   "ivec2 ff_wrap(ivec2 p, ivec2 size) { "
                   "return ivec2(ff_mirror(p.x, size.x), ff_mirror(p.y, size.y)); }"),
    }[texture.extension]
    fetch = ("vec4 ff_texel_at(ivec2 p, ivec2 size) { p = ff_wrap(p, size); "
             "return any(lessThan(p, ivec2(0))) || any(greaterThanEqual(p, size)) ? vec4(0.0) "
             f": texelFetch({SAMPLER}, p, 0); }}")
    size = f"ivec2 size = textureSize({SAMPLER}, 0);"
    if texture.extension == "CLIP":
        closest = (f"{size} if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return vec4(0.0); "
                   f"return texelFetch({SAMPLER}, clamp(ivec2(floor(uv * vec2(size))), ivec2(0), size - 1), 0);")
    else:
        closest = f"{size} return ff_texel_at(ivec2(floor(uv * vec2(size))), size);"
    body = {
        "CLOSEST": closest,
        "LINEAR": (f"{size} vec2 x = uv * vec2(size) - 0.5; ivec2 i = ivec2(floor(x)); vec2 t = x - floor(x); "
                   "return (1.0 - t.y) * ((1.0 - t.x) * ff_texel_at(i, size) "
                   "+ t.x * ff_texel_at(i + ivec2(1, 0), size))"
                   " + t.y * ((1.0 - t.x) * ff_texel_at(i + ivec2(0, 1), size) "
                   "+ t.x * ff_texel_at(i + ivec2(1, 1), size));"),
        "CUBIC": (f"{size} vec2 x = uv * vec2(size) - 0.5; ivec2 i = ivec2(floor(x)); vec2 t = x - floor(x); "
                  "vec4 u = ff_spline(t.x), v = ff_spline(t.y); vec4 sum = vec4(0.0); "
                  "for (int b = 0; b < 4; b++) { vec4 row = vec4(0.0); "
                  "for (int a = 0; a < 4; a++) row += u[a] * ff_texel_at(i + ivec2(a - 1, b - 1), size); "
                  "sum += v[b] * row; } return sum;"),
    }[texture.interpolation]
    # Cycles' color_srgb_to_linear (util/color.h), the alpha as it is
    srgb = ("float ff_srgb(float c) { return c < 0.04045 ? max(c, 0.0) * (1.0 / 12.92) "
            ": pow((c + 0.055) * (1.0 / 1.055), 2.4); }\n"
            "vec4 ff_srgb_to_linear(vec4 c) { return vec4(ff_srgb(c.r), ff_srgb(c.g), ff_srgb(c.b), c.a); }")
    spline = ("vec4 ff_spline(float t) { return vec4((((-1.0 / 6.0) * t + 0.5) * t - 0.5) * t + (1.0 / 6.0), "
              "((0.5 * t - 1.0) * t) * t + (2.0 / 3.0), ((-0.5 * t + 0.5) * t + 0.5) * t + (1.0 / 6.0), "
              "(1.0 / 6.0) * t * t * t); }")
    # Cycles' svm_image_texture: the colour divided by an alpha other than 0 and 1
    unassociate = "vec4 ff_unassociate(vec4 c) { return c.a != 0.0 && c.a != 1.0 ? vec4(c.rgb / c.a, c.a) : c; }"
    sample = f"vec4 ff_sample(vec2 uv) {{ {body} }}"
    return "\n".join([wrap, fetch, spline, *([srgb] if texture.srgb else []),
                      *([unassociate] if texture.unassociate else []), sample, ""])
