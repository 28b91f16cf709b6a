"""Compiled programs, one per draw key, kept for the session.

Mesa compiles a fixed-function vertex program once per state key and keeps
it; so does this cache: ``core.raster`` writes the GLSL of a draw key
(which holds the material's structural key, with no light's identity), and
the program compiled from it serves every material, object and frame with
that key.  Each compile is timed for the report.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gpu

from ...core.raster import (COLOUR_OUT, DEPTH_OUT, FRAME_BLOCK, FRAME_STRUCT, MATERIAL_BLOCK,
                            OBJECT_BLOCK, OBJECT_STRUCT, OPACITY_OUT, BLENDED_SAMPLERS, SAMPLER, DrawKey,
                            ProgramSource, program_source)

GLSL_TYPES = {"float": "FLOAT", "vec2": "VEC2", "vec3": "VEC3", "vec4": "VEC4"}


@dataclass
class Program:
    """A compiled program and what drawing with it needs to know."""

    source: ProgramSource
    shader: gpu.types.GPUShader
    seconds: float


class ProgramCache:
    """Programs by draw key; ``compiled`` lists (key, seconds) in the order
    they were compiled, for the report."""

    def __init__(self):
        self.programs: dict[DrawKey, Program] = {}
        self.compiled: list[tuple[DrawKey, float]] = []
        self.failed: dict[DrawKey, Exception] = {}  # tried once, not again each frame

    def get(self, key: DrawKey) -> Program:
        """The program of ``key``, compiled on first use; the error it
        failed with (``TooManyNumbers`` when its numbers do not fit one
        block) is raised again without another try."""
        program = self.programs.get(key)
        if program is None:
            if key in self.failed:
                raise self.failed[key]
            try:
                source = program_source(key)
                start = time.perf_counter()
                shader = gpu.shader.create_from_info(create_info(source, len(self.programs)))
            except Exception as error:
                self.failed[key] = error
                raise
            seconds = time.perf_counter() - start
            program = self.programs[key] = Program(source, shader, seconds)
            self.compiled.append((key, seconds))
        return program


def create_info(source: ProgramSource, serial: int) -> gpu.types.GPUShaderCreateInfo:
    """Blender's description of ``source``: attributes, interface, blocks
    (frame, object, material), the texture and the two outputs (a blended
    program: the depth textures it peels between, the accumulation
    it draws under and its two outputs)."""
    info = gpu.types.GPUShaderCreateInfo()
    for slot, (name, type_) in enumerate(source.attributes):
        info.vertex_in(slot, GLSL_TYPES[type_], name)
    interface = gpu.types.GPUStageInterfaceInfo(f"ff_interface_{serial}")
    for name, type_, qualifier in source.varyings:
        (interface.flat if qualifier == "flat" else interface.smooth)(GLSL_TYPES[type_], name)
    info.vertex_out(interface)
    info.typedef_source("\n".join([FRAME_STRUCT, OBJECT_STRUCT, source.material_struct]))
    for slot, (struct, name) in enumerate((FRAME_BLOCK, OBJECT_BLOCK, MATERIAL_BLOCK)):
        info.uniform_buf(slot, struct, name)
    samplers = [(SAMPLER, "FLOAT_2D")] if source.samples_texture else []
    if source.blended:  # the two depth textures as depth samplers (Metal and Vulkan tell them apart), then colours
        samplers += [(name, "DEPTH_2D" if n < 2 else "FLOAT_2D") for n, name in enumerate(BLENDED_SAMPLERS)]
    for slot, (name, kind) in enumerate(samplers):
        info.sampler(slot, kind, name)
    info.fragment_out(0, "VEC4", COLOUR_OUT)
    if source.blended:
        info.fragment_out(1, "VEC4", OPACITY_OUT)
    else:
        info.fragment_out(1, "FLOAT", DEPTH_OUT)
    info.vertex_source(source.vertex)
    info.fragment_source(source.fragment)
    return info
