"""Drawing a frame as GL 2.1 drew it: depth test, every triangle once per sample.

:class:`Renderer` keeps what outlives a frame (programs, meshes, textures,
uniform buffers, the framebuffer); :meth:`Renderer.prepare` brings the
frame's meshes, textures and programs up (reading only what changed) and
:meth:`Renderer.draw` draws them under a camera into a float colour and a
depth image.  Numbers go to uniform buffers: the frame's (view and
projection, viewer), one per object (matrices, colour) and one per
material (``core.uniforms``).  Several samples are drawn each with the
projection moved by a sub-pixel offset and averaged (a box filter one
pixel wide); one sample is the pixel centre exactly.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator

import gpu
import numpy as np

from ...core import plan
from ...core.projection import determinant, jittered, normal_matrix, through_lens, view_axis
from ...core.raster import FRAME_BLOCK, MATERIAL_BLOCK, NO_DEPTH, OBJECT_BLOCK, BLENDED_SAMPLERS, SAMPLER
from .meshes import MeshCache, Uploaded
from .programs import Program, ProgramCache
from .scene import Frame, MaterialDraw
from .textures import TextureCache


@dataclass
class DrawCall:
    program: Program
    uploaded: Uploaded
    start: int
    count: int
    obj: int  # index into the frame's object uniform buffers
    material: MaterialDraw
    texture: gpu.types.GPUTexture | None


@dataclass
class Prepared:
    """A frame ready to draw: its calls (opaque ones, and blended ones
    drawn by depth peeling), and its materials' numbers (without the
    camera-dependent light frames)."""

    frame: Frame
    calls: list[DrawCall]
    numbers: dict[str, dict]  # material name -> input name -> value
    programs: dict[str, Program]  # material name -> program
    timings: dict[str, float] = field(default_factory=dict)
    blended: list[DrawCall] = field(default_factory=list)
    #: over the samples drawn since :meth:`Renderer.draw` began: the most
    #: blended layers a pixel had, and how many pixels had more than the
    #: frame's Blend Layers (in the sample with the most)
    most_layers: int = 0
    pixels_over: int = 0


class Renderer:
    """The GPU side of the engine, kept across frames and redraws."""

    def __init__(self):
        self.programs = ProgramCache()
        self.meshes = MeshCache()
        self.textures = TextureCache()
        self._frame_buffer: gpu.types.GPUUniformBuf | None = None
        self._object_buffers: list[gpu.types.GPUUniformBuf] = []
        self._material_buffers: dict[str, tuple[int, gpu.types.GPUUniformBuf]] = {}
        self._target: tuple | None = None
        self._read_buffers: dict[tuple, gpu.types.Buffer] = {}
        self._reads = 0
        self._peeling: dict | None = None
        self._view_projection = np.eye(4)  # the sample's, as the frame block has it

    # -- preparing ----------------------------------------------------------

    def prepare(self, frame: Frame) -> Prepared:
        """Upload what ``frame`` draws that is not on the GPU yet (or whose
        geometry changed), find its programs; one report line per problem."""
        start = time.perf_counter()
        reads, uploads = self.meshes.reads, self.meshes.uploads
        compiled = len(self.programs.compiled)
        programs: dict[str, Program] = {}
        numbers: dict[str, dict] = {}
        for name, material in frame.materials.items():
            try:
                programs[name] = self.programs.get(material.draw_key)
            except Exception as error:  # noqa: BLE001 - one line, never a failed render
                frame.problems.append(f"Material {material.params.name!r}: its program did not compile "
                                      f"({type(error).__name__}: {_first_line(error)}): left out")
                continue
            numbers[name] = {plan.number_input(slot, n): v for (slot, n), v in
                             plan.numbers(material.key, material.params, frame.lights, frame.scene).items()}
        calls: list[DrawCall] = []
        keep = set()
        for index, item in enumerate(frame.objects):
            keep.add(item.geometry)
            if normal_matrix(item.matrix) is None:
                continue
            for slot, material in enumerate(item.slots):
                program = programs.get(material.name)
                if program is None:
                    continue
                uploaded = self.meshes.uploaded(item.geometry, item.mesh, material.spec, len(item.slots),
                                                item.flagged)
                if uploaded.batch is None or slot not in uploaded.ranges:
                    continue
                texture = None
                if material.texture is not None:
                    image = material.texture.image
                    texture, problem = self.textures.get(image, ("Image", image.name_full) in frame.changed_ids
                                                         or not frame.changed_ids)
                    if problem is not None and problem not in frame.problems:
                        frame.problems.append(problem)
                first, count = uploaded.ranges[slot]
                calls.append(DrawCall(program, uploaded, first, count, index, material, texture))
        self.meshes.keep_only(keep)
        calls.sort(key=lambda c: id(c.program))
        prepared = Prepared(frame, [c for c in calls if not c.program.source.blended], numbers, programs,
                            blended=[c for c in calls if c.program.source.blended])
        prepared.timings.update(prepare=time.perf_counter() - start, mesh_reads=self.meshes.reads - reads,
                                mesh_uploads=self.meshes.uploads - uploads,
                                programs_compiled=len(self.programs.compiled) - compiled)
        return prepared

    # -- drawing ------------------------------------------------------------

    def draw(self, prepared: Prepared, camera_matrix: np.ndarray, view: np.ndarray, projection: np.ndarray,
             width: int, height: int, offsets: np.ndarray, should_stop=lambda: False, with_depth: bool = True,
             lens: tuple[np.ndarray, float] | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """The frame seen through ``view`` and ``projection`` (world to eye,
        eye to clip; ``camera_matrix`` the viewer's world matrix): colour
        (H, W, 4) and, ``with_depth``, depth (H, W), row 0 at the bottom,
        averaged over the sub-pixel ``offsets`` (the depth: the nearest).
        With ``lens`` (a point of the aperture per offset, and the focus
        distance: ``camera.aperture``), each sample looks through its own
        point of the lens: depth of field, by the accumulation buffer.  One
        sample's colour is the read-back memory itself (valid as
        ``read_target`` says)."""
        start = time.perf_counter()
        prepared.most_layers = prepared.pixels_over = 0
        colour = np.zeros((height, width, 4), np.float64) if len(offsets) > 1 else None
        depth = np.full((height, width), NO_DEPTH, np.float32) if with_depth else None
        draw_seconds = read_seconds = 0.0
        for number, offset in enumerate(offsets):
            if should_stop():
                break
            t0 = time.perf_counter()
            sample_projection, eye = projection, None
            if lens is not None:
                points, focus = lens
                sample_projection = through_lens(projection, points[number], focus)
                eye = camera_matrix @ _translation(points[number])
            self.draw_target(prepared, camera_matrix, view, sample_projection, width, height, offset,
                             numbers=number == 0, eye=eye, with_depth=with_depth)
            t1 = time.perf_counter()
            sample, sample_depth = self.read_target(with_depth)
            t2 = time.perf_counter()
            draw_seconds += t1 - t0
            read_seconds += t2 - t1
            if depth is not None and sample_depth is not None:
                depth = np.minimum(depth, sample_depth)
            if colour is None:
                colour = sample
            else:
                colour += sample
        if colour is None:
            colour = np.zeros((height, width, 4), np.float32)
        elif len(offsets) > 1:
            colour = (colour / len(offsets)).astype(np.float32)
        prepared.timings.update(draw=draw_seconds, read_back=read_seconds, frame=time.perf_counter() - start)
        if prepared.blended:
            prepared.timings.update(blend_layers=prepared.most_layers)
            line = layers_line(prepared.frame.blend_layers, prepared.pixels_over, prepared.most_layers)
            if line is not None and line not in prepared.frame.problems:
                prepared.frame.problems.append(line)
        return colour, depth

    def draw_target(self, prepared: Prepared, camera_matrix: np.ndarray, view: np.ndarray, projection: np.ndarray,
                    width: int, height: int, offset=(0.0, 0.0), numbers: bool = True,
                    eye: np.ndarray | None = None, with_depth: bool = True) -> gpu.types.GPUTexture:
        """Draw one sample into the float target (``numbers``: write the
        objects' and materials' buffers first; ``eye``: the viewer's world
        matrix where it sees from another point, a point of the lens;
        without ``with_depth`` the depth image is neither cleared nor
        written: less for the rasteriser to fill); its colour texture.  The
        depth values start at :data:`NO_DEPTH`, the colour at the
        background.  Blended calls are drawn after the opaque ones by depth
        peeling (:meth:`_peel`), into the same colour."""
        frame = prepared.frame
        if numbers:
            self._write_objects(frame)
            self._write_materials(prepared, camera_matrix)
        framebuffer, colour_texture, depth_values = self._framebuffer(width, height)
        if not with_depth:
            framebuffer = self._colour_only()
        self._write_frame(view, jittered(projection, offset, width, height), camera_matrix if eye is None else eye)
        with framebuffer.bind():
            framebuffer.clear(color=frame.background, depth=1.0)  # every colour slot
        if with_depth:
            with depth_values.bind():  # the background's depth is Cycles' "nothing", whatever the film
                depth_values.clear(color=(NO_DEPTH, 0.0, 0.0, 0.0))
        with framebuffer.bind():
            gpu.state.depth_test_set("LESS_EQUAL")
            gpu.state.depth_mask_set(True)
            gpu.state.face_culling_set("NONE")
            gpu.state.blend_set("NONE")
            self._draw_calls(prepared.calls)
            gpu.state.depth_test_set("NONE")
        if prepared.blended:
            self._peel(prepared, width, height)
        return colour_texture

    # -- blending -----------------------------------------------------------

    def _peel(self, prepared: Prepared, width: int, height: int) -> None:
        """The blended calls over the opaque image, as GL draws them back to
        front per fragment (GL 2.1 section 4.1.8), by depth peeling: first
        each pixel's blended fragments in front of the opaque surfaces are
        counted; then, nearest first, each layer (the nearest fragment
        behind the layer before) is drawn "under" the accumulation of the
        layers in front of it (``core.raster``: C += T_acc E, T_acc *= T,
        E and T its own blend's).  Each blend is affine in what is behind,
        so this is the back-to-front image for any mix of blends.  The two
        accumulations are taken in turn, each layer writing only where it
        has a fragment: a pixel's own is the one holding more layers
        (layers nest, so a pixel without a fragment in one layer has none
        in any later).  At most the frame's Blend Layers are peeled, the
        nearest ones.  Last, the opaque image D is put under, in place:
        C + T_acc D, alpha 1 - m (1 - D's alpha) with m the mean of T_acc
        (what Cycles' film writes: 1 minus the mean transparency the camera
        ray kept).  Only the pixels the blended meshes' bounding boxes may
        cover are touched (:meth:`_screen_box`)."""
        assert self._target is not None
        box = self._screen_box(prepared, width, height)
        if box is None:
            return
        peel = self._peel_targets(width, height)
        opaque_depth = self._target[5]
        accumulations, depths, peels = peel["accumulations"], peel["depth"], peel["peels"]

        @contextmanager
        def bound(framebuffer: gpu.types.GPUFrameBuffer) -> Iterator[gpu.types.GPUFrameBuffer]:
            with framebuffer.bind():  # a bind resets the scissor box: set it again
                gpu.state.scissor_set(*box)
                gpu.state.scissor_test_set(True)
                yield framebuffer

        with bound(peels[1]) as framebuffer:  # nothing peeled yet: every fragment is behind depth 0
            framebuffer.clear(depth=0.0)
        with bound(accumulations[1][0]) as framebuffer:  # ones, under which every fragment writes 1: counted
            framebuffer.clear(color=(1.0, 1.0, 1.0, 1.0))
        with bound(peel["count"]) as framebuffer:
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.state.depth_test_set("NONE")
            gpu.state.depth_mask_set(False)
            gpu.state.blend_set("ADDITIVE_PREMULT")
            self._draw_calls(prepared.blended, (opaque_depth, depths[1], *accumulations[1][1:]))
            gpu.state.blend_set("NONE")
            counts = self._read_box(framebuffer, box)
        with bound(accumulations[1][0]) as framebuffer:
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
        most = int(counts.max(initial=0.0))
        limit = max(1, prepared.frame.blend_layers)
        prepared.most_layers = max(prepared.most_layers, most)
        prepared.pixels_over = max(prepared.pixels_over, int(np.count_nonzero(counts > limit)))
        layers = min(most, limit)
        if not layers:  # no blended fragment in front of the opaque image: it stays as it is
            gpu.state.scissor_test_set(False)
            return
        with bound(accumulations[0][0]) as framebuffer:
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
        for layer in range(layers):  # reads accumulation layer % 2 and the depth before, writes the others
            with bound(peels[layer % 2]) as framebuffer:
                framebuffer.clear(depth=1.0)
                gpu.state.depth_test_set("LESS")
                gpu.state.depth_mask_set(True)
                self._draw_calls(prepared.blended, (opaque_depth, depths[(layer + 1) % 2],
                                                    *accumulations[layer % 2][1:]))
                gpu.state.depth_test_set("NONE")
        textures = {"colour_0": accumulations[0][1], "opacity_0": accumulations[0][2],
                    "colour_1": accumulations[1][1], "opacity_1": accumulations[1][2]}
        with bound(peel["colour"]):  # D T_acc (alpha m D.a), then + C (alpha + 1 - m)
            _full_screen("kept", {k: v for k, v in textures.items() if k.startswith("opacity")}, "MULTIPLY")
            _full_screen("added", textures, "ADDITIVE_PREMULT")
        gpu.state.scissor_test_set(False)

    def _screen_box(self, prepared: Prepared, width: int, height: int) -> tuple[int, int, int, int] | None:
        """The pixels (x, y, width, height) the blended calls may cover: the
        box around their meshes' bounding boxes as this sample projects
        them, a pixel wider each way; the whole frame where one reaches
        behind the eye or has no finite bounds; None where none is seen."""
        whole = (0, 0, width, height)
        corners, matrices = [], []
        for call in prepared.blended:
            bounds = call.uploaded.bounds
            if bounds is None:
                return whole
            corners.append(np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2], 1.0]
                                     for i in (0, 1) for j in (0, 1) for k in (0, 1)]))
            matrices.append(self._view_projection @ prepared.frame.objects[call.obj].matrix)
        clip = np.einsum("nij,ncj->nci", np.array(matrices), np.array(corners)).reshape(-1, 4)
        if not np.isfinite(clip).all() or (clip[:, 3] <= 1e-6).any():
            return whole
        ndc = clip[:, :3] / clip[:, 3:]
        if (ndc[:, 2] < -1.0).all() or (ndc[:, 2] > 1.0).all():
            return None
        size = np.array([width, height])
        low = np.clip(np.floor((ndc[:, :2].min(axis=0) + 1.0) * 0.5 * size) - 1, 0, size).astype(int)
        high = np.clip(np.ceil((ndc[:, :2].max(axis=0) + 1.0) * 0.5 * size) + 1, 0, size).astype(int)
        if (high <= low).any():
            return None
        return int(low[0]), int(low[1]), int(high[0] - low[0]), int(high[1] - low[1])

    def _read_box(self, framebuffer: gpu.types.GPUFrameBuffer, box: tuple[int, int, int, int]) -> np.ndarray:
        """The first attachment's red over ``box`` (x, y, width, height)."""
        x, y, width, height = box
        buffer = gpu.types.Buffer("FLOAT", width * height)
        framebuffer.read_color(x, y, width, height, 1, 0, "FLOAT", data=buffer)
        return np.frombuffer(memoryview(buffer), np.float32)

    def read_target(self, with_depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """The target's colour (H, W, 4) and depth (H, W) (None without
        ``with_depth``), row 0 at the bottom: views of read-back memory the
        renderer keeps, valid for this read and the next (a stereo frame's
        two views), overwritten by the one after (copy what must last)."""
        assert self._target is not None, "read_target before draw_target"
        width, height, framebuffer = self._target[:3]
        self._reads += 1
        with framebuffer.bind():
            colour = self._read(framebuffer, width, height, 4, 0)
            return colour, self._read(framebuffer, width, height, 1, 1) if with_depth else None

    def _read(self, framebuffer: gpu.types.GPUFrameBuffer, width: int, height: int, channels: int, slot: int
              ) -> np.ndarray:
        """One attachment read back into memory kept for later frames (two
        buffers taken in turn): a new buffer each frame costs a fresh
        allocation's page faults, a fifth of a 1920 x 1080 float read-back."""
        key = (width, height, channels, slot, self._reads % 2)
        buffer = self._read_buffers.get(key)
        if buffer is None:
            self._read_buffers = {k: b for k, b in self._read_buffers.items() if k[:2] == (width, height)}
            buffer = self._read_buffers[key] = gpu.types.Buffer("FLOAT", width * height * channels)
        framebuffer.read_color(0, 0, width, height, channels, slot, "FLOAT", data=buffer)
        values = np.frombuffer(memoryview(buffer), np.float32)  # the buffer itself: no copy
        return values.reshape(height, width, channels) if channels > 1 else values.reshape(height, width)

    def _draw_calls(self, calls: list[DrawCall], peeling: tuple | None = None) -> None:
        """Draw ``calls``; blended ones with the textures ``peeling``
        (``core.raster.BLENDED_SAMPLERS``: the opaque surfaces' depth, the
        layer peeled before, the accumulation's colour and opacity)."""
        bound = None
        for call in calls:
            shader = call.program.shader
            if shader is not bound:
                shader.bind()
                shader.uniform_block(FRAME_BLOCK[1], self._frame_buffer)
                for name, texture in zip(BLENDED_SAMPLERS, peeling or ()):
                    shader.uniform_sampler(name, texture)
                bound = shader
            shader.uniform_block(OBJECT_BLOCK[1], self._object_buffers[call.obj])
            shader.uniform_block(MATERIAL_BLOCK[1], self._material_buffers[call.material.name][1])
            if call.program.source.samples_texture:
                shader.uniform_sampler(SAMPLER, call.texture)
            batch = call.uploaded.batch
            assert batch is not None  # prepare() makes a call only of an uploaded stream
            batch.draw_range(shader, elem_start=call.start, elem_count=call.count)

    # -- uniform buffers ----------------------------------------------------

    def _write_frame(self, view: np.ndarray, projection: np.ndarray, camera_matrix: np.ndarray) -> None:
        eye = np.asarray(camera_matrix, float)[:3, 3]
        self._view_projection = projection @ view
        data = np.concatenate([_column_major(self._view_projection), _column_major(view),
                               [*eye, 1.0], [*view_axis(camera_matrix), 0.0]]).astype(np.float32).tobytes()
        if self._frame_buffer is None:
            self._frame_buffer = gpu.types.GPUUniformBuf(data)
        else:
            self._frame_buffer.update(data)

    def _write_objects(self, frame: Frame) -> None:
        for index, item in enumerate(frame.objects):
            normals = normal_matrix(item.matrix)
            if normals is None:
                normals = np.zeros((3, 3))
            normal4 = np.eye(4)
            normal4[:3, :3] = normals
            facing = -1.0 if determinant(item.matrix) < 0.0 else 1.0
            data = np.concatenate([_column_major(item.matrix), _column_major(normal4), [*item.colour, 1.0],
                                   [facing, float(item.holdout), 0.0, 0.0]]).astype(np.float32).tobytes()
            if index < len(self._object_buffers):
                self._object_buffers[index].update(data)
            else:
                self._object_buffers.append(gpu.types.GPUUniformBuf(data))

    def _write_materials(self, prepared: Prepared, camera_matrix: np.ndarray) -> None:
        frame = prepared.frame
        for name, program in prepared.programs.items():
            material = frame.materials[name]
            values = dict(prepared.numbers[name])
            for (slot, n), value in plan.frames(material.key, frame.lights, camera_matrix).items():
                values[plan.number_input(slot, n)] = value
            data = program.source.layout.pack(values).tobytes()
            size, buffer = self._material_buffers.get(name, (0, None))
            if buffer is None or size != len(data):
                self._material_buffers[name] = (len(data), gpu.types.GPUUniformBuf(data))
            else:
                buffer.update(data)

    def _framebuffer(self, width: int, height: int):
        if self._target is None or self._target[:2] != (width, height):
            colour = gpu.types.GPUTexture((width, height), format="RGBA32F")
            depth_value = gpu.types.GPUTexture((width, height), format="R32F")
            depth = gpu.types.GPUTexture((width, height), format="DEPTH_COMPONENT32F")
            framebuffer = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=(colour, depth_value))
            depth_values = gpu.types.GPUFrameBuffer(color_slots=(depth_value,))
            colour_only = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=(colour,))
            self._target = (width, height, framebuffer, colour, depth_value, depth, depth_values, colour_only)
        return self._target[2], self._target[3], self._target[6]

    def _peel_targets(self, width: int, height: int) -> dict:
        """Depth peeling's textures and framebuffers at the frame's size:
        the count, two accumulations (colour, opacity) and two
        depth textures, taken in turn (a layer's framebuffer: one depth and
        the other accumulation), and the frame's colour alone (the
        composite is drawn into it)."""
        assert self._target is not None
        if self._peeling is None or self._peeling["size"] != (width, height):
            def texture(kind: str = "RGBA32F") -> gpu.types.GPUTexture:
                return gpu.types.GPUTexture((width, height), format=kind)
            count = texture("R32F")
            depths = (texture("DEPTH_COMPONENT32F"), texture("DEPTH_COMPONENT32F"))
            accumulations = []
            for _ in range(2):
                colour, opacity = texture(), texture()
                accumulations.append((gpu.types.GPUFrameBuffer(color_slots=(colour, opacity)), colour, opacity))
            self._peeling = {
                "size": (width, height), "count_texture": count, "depth": depths,
                "peels": tuple(gpu.types.GPUFrameBuffer(depth_slot=depths[n], color_slots=accumulations[1 - n][1:])
                               for n in range(2)),
                "count": gpu.types.GPUFrameBuffer(color_slots=(count,)),
                "accumulations": accumulations,
                "colour": gpu.types.GPUFrameBuffer(color_slots=(self._target[3],))}
        return self._peeling

    def _colour_only(self) -> gpu.types.GPUFrameBuffer:
        """The target's colour and depth test without the depth values (the
        frame's size: after ``_framebuffer``)."""
        assert self._target is not None
        return self._target[7]


def _first_line(error: Exception) -> str:
    lines = str(error).strip().splitlines()
    return lines[0] if lines else ""


def _translation(point) -> np.ndarray:
    """A move by ``point`` (x, y) in the camera's own plane."""
    move = np.eye(4)
    move[:2, 3] = point
    return move


def _column_major(matrix: np.ndarray) -> np.ndarray:
    return np.asarray(matrix, float).T.ravel()


def layers_line(limit: int, pixels_over: int, most: int) -> str | None:
    """The report's line where ``pixels_over`` pixels had more blended
    layers than Blend Layers (``limit``) draws, ``most`` at most (None
    where none had)."""
    if not pixels_over:
        return None
    return (f"Blend Layers {limit}: {pixels_over} pixels have more blended surfaces in front of the opaque "
            f"ones (up to {most}): the nearest {limit} are drawn over what is behind them, up to "
            f"{most - limit} farther ones left out (raise Blend Layers to draw them)")


#: The composite's full-screen passes read the accumulation holding more
#: layers (``texel``: the pixel's texel of a sampler).
_PICK = """
#define texel(image) texelFetch(image, ivec2(gl_FragCoord.xy), 0)
#define ff_second (texel(opacity_1).a > texel(opacity_0).a)
"""
#: Depth peeling's full-screen passes, by name: the samplers each reads and
#: its body.
_PASSES = {
    # multiplied into the opaque image D: D T_acc, alpha m D.a (m: the mean of T_acc)
    "kept": (("opacity_0", "opacity_1"), (
        "vec3 kept = vec3(1.0) - (ff_second ? texel(opacity_1).rgb : texel(opacity_0).rgb);\n"
        "  out_colour = vec4(kept, (kept.r + kept.g + kept.b) / 3.0);")),
    # then added: C, alpha 1 - m
    "added": (("colour_0", "opacity_0", "colour_1", "opacity_1"), (
        "bool second = ff_second;\n"
        "  vec3 kept = vec3(1.0) - (second ? texel(opacity_1).rgb : texel(opacity_0).rgb);\n"
        "  out_colour = vec4(second ? texel(colour_1).rgb : texel(colour_0).rgb, "
        "1.0 - (kept.r + kept.g + kept.b) / 3.0);")),
}
_pass_programs: dict = {}


def _full_screen(name: str, textures: dict, blend: str = "NONE") -> None:
    """Draw the full-screen pass ``name`` (``_PASSES``) reading ``textures``
    into the bound framebuffer, one fragment per pixel (within the
    scissor box), with ``blend``."""
    from gpu_extras.batch import batch_for_shader
    if name not in _pass_programs:
        samplers, body = _PASSES[name]
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "pos")
        for slot, sampler in enumerate(samplers):
            info.sampler(slot, "FLOAT_2D", sampler)
        info.fragment_out(0, "VEC4", "out_colour")
        info.vertex_source("void main() { gl_Position = vec4(pos, 0.0, 1.0); }")
        info.fragment_source(_PICK + "void main()\n{\n  " + body + "\n}\n")
        shader = gpu.shader.create_from_info(info)
        corners = ((-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0))  # one triangle over the whole target
        _pass_programs[name] = (shader, batch_for_shader(shader, "TRIS", {"pos": corners}))
    shader, batch = _pass_programs[name]
    shader.bind()
    for sampler, texture in textures.items():
        shader.uniform_sampler(sampler, texture)
    gpu.state.depth_test_set("NONE")
    gpu.state.blend_set(blend)
    batch.draw(shader)
    gpu.state.blend_set("NONE")


def release() -> None:
    """Let the full-screen passes' programs go (with the session's GPU data)."""
    _pass_programs.clear()
