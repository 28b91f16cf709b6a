"""Mesa's own fixed-function pipeline drawing a Blender scene (tests and
the benchmark only: not shipped).

OSMesa through PyOpenGL, with GL 2.1's own state and nothing of the
engine's: ``glLight`` (positions given under the camera's modelview, so GL
moves them to eye space itself), ``glMaterial``, ``glLightModel`` (global
ambient, local viewer, two-sided, separate specular), ``glShadeModel``,
``glColorMaterial`` with ``glColor`` per vertex, ``GL_NORMALIZE``, the
projection by ``glFrustum``/``glOrtho`` from the camera's view frame, and
the colour read back from a float framebuffer.

Blending is drawn as GL programs of the time drew it: the opaque
materials first, with depth writes; then the blended ones with
``glDepthMask(GL_FALSE)``, ``glEnable(GL_BLEND)`` and each material's
``glBlendFunc`` (Alpha: SRC_ALPHA, ONE_MINUS_SRC_ALPHA; Add: ONE, ONE;
Multiply: DST_COLOR, ZERO; Premultiplied: ONE, ONE_MINUS_SRC_ALPHA), their
primitives sorted back to front by the eye depth of their centroid.  That
is the per-fragment back-to-front image (the oracle's ``composite``) only
where blended surfaces neither intersect nor overlap out of their
centroids' order; elsewhere the sorted image is what a sorted renderer
drew, and differs.  The fragment's alpha is GL's: the diffuse alpha, or
glColor4's under GL_COLOR_MATERIAL tracking the diffuse colour
(interpolated by GL_SMOOTH, the provoking vertex's by GL_FLAT).

GL_SMOOTH draws Blender's loop triangles corner by corner.  GL_FLAT draws
each face as GL drew it: a triangle or a quad (GL_QUADS), whose last
vertex provokes the face's colour, and an n-gon as a polygon whose first
vertex provokes, so it starts at the face's last corner: every face takes
the colour of its last corner.  A second pass draws each primitive's
number unlit, so a comparison knows which face covers each pixel.
"""

from __future__ import annotations

import ctypes
import math
import os
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

COLOR_MATERIAL_MODES = {"AMBIENT_AND_DIFFUSE": "GL_AMBIENT_AND_DIFFUSE", "AMBIENT": "GL_AMBIENT",
                        "DIFFUSE": "GL_DIFFUSE", "SPECULAR": "GL_SPECULAR", "EMISSION": "GL_EMISSION"}
ALPHA_FUNCTIONS = {name: "GL_" + name for name in
                   ("NEVER", "LESS", "EQUAL", "LEQUAL", "GREATER", "NOTEQUAL", "GEQUAL", "ALWAYS")}
#: glBlendFunc's source and destination factors, by the material's blend.
BLEND_FUNCTIONS = {"ALPHA": ("GL_SRC_ALPHA", "GL_ONE_MINUS_SRC_ALPHA"), "ADD": ("GL_ONE", "GL_ONE"),
                   "MULTIPLY": ("GL_DST_COLOR", "GL_ZERO"), "PREMULTIPLIED": ("GL_ONE", "GL_ONE_MINUS_SRC_ALPHA")}
MAX_LIGHTS = 8
#: Primitive numbers are drawn as colours (number + 1) / 2^20, exact in a
#: float framebuffer (GL clamps an unlit colour to [0, 1]).
ID_SCALE = float(2 ** 20)


@dataclass
class Face:
    """One face in world space: corner positions, unit normals and
    current colours (K, 3) each, its loop triangles as corner numbers
    (T, 3), which material and object it belongs to, and the current
    colours' alpha (K,: glColor4's)."""

    positions: np.ndarray
    normals: np.ndarray
    colours: np.ndarray
    triangles: np.ndarray
    material: int
    obj: int
    alphas: np.ndarray | None = None

    def alpha(self, k: int) -> float:
        return 1.0 if self.alphas is None else float(self.alphas[k])


@dataclass
class MesaScene:
    faces: list[Face]
    materials: list  # MaterialParams (None: not fixed-function)
    shade_models: list[str]
    lights: list  # LightParams
    scene: object  # SceneParams
    camera_matrix: np.ndarray
    frame: np.ndarray  # the view frame's corners, camera space
    orthographic: bool
    near: float
    far: float
    width: int
    height: int


def available() -> str | None:
    """None when OSMesa and PyOpenGL can be used, else why not."""
    try:
        from OpenGL import GL, osmesa  # noqa: F401
    except Exception as error:  # noqa: BLE001 - PyOpenGL missing, or no libOSMesa: said, the tests skip
        return f"PyOpenGL with OSMesa is not available: {error}"
    return None


class _Shared:
    """The process's one OSMesa context (devtools/mesa_gl.py draws with it
    too), with two small default buffers to make it current with."""

    def __init__(self):
        from OpenGL import arrays, osmesa
        self.context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not self.context:
            raise RuntimeError("cannot create an OSMesa context")
        self.buffers = [arrays.GLubyteArray.zeros((4, 4, 4)) for _ in range(2)]
        self.turn = 0


_shared: list[_Shared] = []


def make_current() -> None:
    """Make the process's OSMesa context current (made on first use).
    Mesa's OSMesa and Blender's EGL share one dispatch: after Blender drew
    with its GPU context, OSMesa still takes its context for current and
    would skip the switch, leaving GL calls to go to Blender's; making it
    current with the other of its two buffers each time forces the switch."""
    from OpenGL import GL, osmesa
    if not _shared:
        _shared.append(_Shared())
    shared = _shared[0]
    shared.turn = 1 - shared.turn
    if not osmesa.OSMesaMakeCurrent(shared.context, shared.buffers[shared.turn], GL.GL_UNSIGNED_BYTE, 4, 4):
        raise RuntimeError("cannot make the OSMesa context current")


def release_current() -> None:
    """Leave no OSMesa context current: Blender's GPU code (the render
    engine's, and its own at exit) finds the thread's GL as it left it."""
    from OpenGL import GL, osmesa
    osmesa.OSMesaMakeCurrent(None, None, GL.GL_UNSIGNED_BYTE, 0, 0)


class Context:
    """A float framebuffer of one size in the process's OSMesa context,
    bound (and the context made current again) before each use."""

    def __init__(self, width: int, height: int):
        from OpenGL import GL
        self.width, self.height = width, height
        make_current()
        self.framebuffer, self.texture, self.depth = GL.glGenFramebuffers(1), GL.glGenTextures(1), \
            GL.glGenRenderbuffers(1)
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.texture)
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA32F, width, height, 0, GL.GL_RGBA, GL.GL_FLOAT, None)
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self.depth)
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24, width, height)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self.framebuffer)
        GL.glFramebufferTexture2D(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_TEXTURE_2D, self.texture, 0)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, self.depth)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)

    def current(self) -> None:
        from OpenGL import GL
        make_current()
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self.framebuffer)

    def read(self) -> np.ndarray:
        """The framebuffer (H, W, 4), row 0 at the top."""
        from OpenGL import GL
        pixels = GL.glReadPixels(0, 0, self.width, self.height, GL.GL_RGBA, GL.GL_FLOAT)
        values = np.frombuffer(np.asarray(pixels, np.float32).tobytes(), np.float32)
        return values.reshape(self.height, self.width, 4)[::-1].copy()

    def done(self) -> None:
        """The default framebuffer bound again, and no context current."""
        from OpenGL import GL
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        release_current()


_contexts: dict[tuple[int, int], Context] = {}


def context(width: int, height: int) -> Context:
    """The framebuffer of this size (made once)."""
    if (width, height) not in _contexts:
        _contexts[(width, height)] = Context(width, height)
    return _contexts[(width, height)]


def _projection(scene: MesaScene) -> None:
    from OpenGL import GL
    tr, br, _bl, tl = (np.asarray(c, float) for c in scene.frame)
    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadIdentity()
    if scene.orthographic:
        GL.glOrtho(tl[0], tr[0], br[1], tr[1], scene.near, scene.far)
    else:
        scale = scene.near / -tr[2]
        GL.glFrustum(tl[0] * scale, tr[0] * scale, br[1] * scale, tr[1] * scale, scene.near, scene.far)
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadMatrixd(np.linalg.inv(scene.camera_matrix).T.ravel())


def _lights(scene: MesaScene) -> None:
    from OpenGL import GL
    from bl_ext.user_default.fixed_function.core.lighting import light_frame
    for index in range(MAX_LIGHTS):
        GL.glDisable(GL.GL_LIGHT0 + index)
    if len(scene.lights) > MAX_LIGHTS:
        raise ValueError(f"GL has {MAX_LIGHTS} lights, the scene {len(scene.lights)}")
    for index, light in enumerate(scene.lights):
        position, axis = light_frame(light, scene.camera_matrix)
        set_light(index, light, position, axis)


def set_light(index: int, light, position, axis) -> None:
    """GL_LIGHT0 + ``index`` on, as ``light`` (a ``LightParams``) placed at
    ``position`` with its ``axis`` (the spot shines along -axis), both in
    the modelview space current when it is set."""
    from OpenGL import GL
    gl_light = GL.GL_LIGHT0 + index
    GL.glEnable(gl_light)
    GL.glLightfv(gl_light, GL.GL_POSITION, (*axis, 0.0) if light.kind == "DIRECTIONAL" else (*position, 1.0))
    GL.glLightfv(gl_light, GL.GL_AMBIENT, (*light.ambient, 1.0))
    GL.glLightfv(gl_light, GL.GL_DIFFUSE, (*light.diffuse, 1.0))
    GL.glLightfv(gl_light, GL.GL_SPECULAR, (*light.specular, 1.0))
    GL.glLightf(gl_light, GL.GL_CONSTANT_ATTENUATION, light.constant_attenuation)
    GL.glLightf(gl_light, GL.GL_LINEAR_ATTENUATION, light.linear_attenuation)
    GL.glLightf(gl_light, GL.GL_QUADRATIC_ATTENUATION, light.quadratic_attenuation)
    if light.kind == "SPOT":
        GL.glLightfv(gl_light, GL.GL_SPOT_DIRECTION, tuple(-np.asarray(axis, float)))
        GL.glLightf(gl_light, GL.GL_SPOT_CUTOFF, math.degrees(min(light.spot_cutoff, math.pi / 2)))
        GL.glLightf(gl_light, GL.GL_SPOT_EXPONENT, light.spot_exponent)
    else:
        GL.glLightf(gl_light, GL.GL_SPOT_CUTOFF, 180.0)


def _material(material) -> None:
    """The material's glMaterial, alpha test and glColorMaterial.  Colour
    tracking goes off first: while it is on, the tracked colours follow
    the current colour and a glMaterial of them would not hold (the last
    glColor of the material before would colour this one)."""
    from OpenGL import GL
    face = GL.GL_FRONT_AND_BACK
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    GL.glMaterialfv(face, GL.GL_AMBIENT, (*material.ambient, 1.0))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, (*material.diffuse, getattr(material, "alpha", 1.0)))
    GL.glMaterialfv(face, GL.GL_SPECULAR, (*(material.specular if material.model != "LAMBERT" else (0, 0, 0)), 1.0))
    GL.glMaterialfv(face, GL.GL_EMISSION, (*material.emission, 1.0))
    GL.glMaterialf(face, GL.GL_SHININESS, material.shininess)
    _alpha_test(material)
    if material.color_material in COLOR_MATERIAL_MODES:
        GL.glColorMaterial(face, getattr(GL, COLOR_MATERIAL_MODES[material.color_material]))
        GL.glEnable(GL.GL_COLOR_MATERIAL)


def _alpha_test(material) -> None:
    """GL_ALPHA_TEST with ``glAlphaFunc`` as the material tests, or off."""
    from OpenGL import GL
    function = getattr(material, "alpha_test", "NONE")
    if function in ALPHA_FUNCTIONS:
        GL.glAlphaFunc(getattr(GL, ALPHA_FUNCTIONS[function]), material.alpha_reference)
        GL.glEnable(GL.GL_ALPHA_TEST)
    else:
        GL.glDisable(GL.GL_ALPHA_TEST)


def blends(material) -> bool:
    """Whether ``material`` is drawn blended (after the opaque ones)."""
    return material is not None and getattr(material, "blend", "OPAQUE") in BLEND_FUNCTIONS


def _blend(material) -> None:
    """``glBlendFunc`` of the material's blend (blending is on)."""
    from OpenGL import GL
    source, destination = BLEND_FUNCTIONS[material.blend]
    GL.glBlendFunc(getattr(GL, source), getattr(GL, destination))


Primitive = tuple[int, "int | None"]  # a face, and its loop triangle (None: the whole GL_FLAT face)


def primitives(scene: MesaScene) -> list[Primitive]:
    """Every primitive GL is given, numbered as the primitive pass numbers
    them: material by material (fixed-function ones), face by face, a
    GL_FLAT face whole, a GL_SMOOTH one loop triangle by loop triangle."""
    found: list[Primitive] = []
    for number, material in enumerate(scene.materials):
        if material is None:
            continue
        for i, face in enumerate(scene.faces):
            if face.material == number:
                found += [(i, None)] if scene.shade_models[number] == "FLAT" else \
                    [(i, t) for t in range(len(face.triangles))]
    return found


def back_to_front(scene: MesaScene, chosen: list[int]) -> list[int]:
    """The primitives numbered ``chosen`` (of :func:`primitives`) sorted
    farthest first by the eye depth of their centroid (the face's corners
    for a GL_FLAT face, the loop triangle's otherwise), as sorted renderers
    sorted; equal depths keep their order."""
    listed = primitives(scene)
    camera = np.asarray(scene.camera_matrix, float)
    axis = camera[:3, 2] / np.linalg.norm(camera[:3, 2])
    depths = []
    for number in chosen:
        index, triangle = listed[number]
        face = scene.faces[index]
        corners = face.positions if triangle is None else face.positions[face.triangles[triangle]]
        depths.append(-float(np.dot(corners.mean(axis=0) - camera[:3, 3], axis)))
    order = sorted(range(len(chosen)), key=lambda k: -depths[k])
    return [chosen[k] for k in order]


def render(context: Context, scene: MesaScene) -> tuple[np.ndarray, np.ndarray, list, float]:
    """Mesa's image of ``scene`` (H, W, 4, row 0 at the top), the number
    of the nearest primitive drawn at each pixel (-1 for none: what the
    alpha test discards is not drawn), each primitive as
    (face, loop triangle of the face or None for a whole GL_FLAT face),
    and the seconds the lit pass took.  Blended materials are drawn after
    the opaque ones, sorted back to front (the module's docstring); the
    image's alpha is then what their blend functions made of it, so
    coverage is read from the primitive numbers."""
    from OpenGL import GL
    context.current()
    _state(scene)
    start = time.perf_counter()
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glEnable(GL.GL_LIGHTING)
    _lights(scene)
    params = scene.scene
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (*params.global_ambient, 1.0))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, int(params.local_viewer))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, int(params.two_sided))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, GL.GL_SEPARATE_SPECULAR_COLOR if params.separate_specular
                     else GL.GL_SINGLE_COLOR)
    (GL.glEnable if params.separate_specular else GL.glDisable)(GL.GL_COLOR_SUM)
    _fog(params)
    # GL 2.1's framebuffers held [0, 1]: a float one clamps only when asked
    clamp = GL.GL_TRUE if params.clamp else GL.GL_FALSE
    GL.glClampColor(GL.GL_CLAMP_FRAGMENT_COLOR, clamp)
    GL.glClampColor(GL.GL_CLAMP_VERTEX_COLOR, clamp)
    listed = primitives(scene)
    is_blended = [blends(scene.materials[scene.faces[i].material]) for i, _t in listed]
    opaque = [n for n, blended_here in enumerate(is_blended) if not blended_here]
    blended = back_to_front(scene, [n for n, blended_here in enumerate(is_blended) if blended_here])
    _draw_all(scene, listed, opaque, lit=True)
    if blended:
        GL.glDepthMask(GL.GL_FALSE)
        GL.glEnable(GL.GL_BLEND)
        _draw_all(scene, listed, blended, lit=True)
        GL.glDisable(GL.GL_BLEND)
        GL.glDepthMask(GL.GL_TRUE)
    GL.glFinish()
    seconds = time.perf_counter() - start
    image = context.read()
    GL.glDisable(GL.GL_LIGHTING)
    GL.glDisable(GL.GL_FOG)
    ids = _ids(context, scene, listed, range(len(listed)))
    context.done()
    return image, ids, listed, seconds


def layers(context: Context, scene: MesaScene) -> np.ndarray:
    """The primitive numbers (as :func:`render` numbers them) of each
    layer a blended frame is made of, (L, H, W): the opaque materials'
    nearest primitive, then, for each blended material and object, its
    nearest primitive in front of the opaque ones (-1 for none).  A pixel
    whose every layer has the same surface around it sees no edge of any
    (an object's own surfaces behind its nearest are not told apart: for
    GL_SMOOTH the object is the region, and a GL_FLAT face's edge behind
    another face of its object is not found)."""
    context.current()
    _state(scene)
    listed = primitives(scene)
    groups: dict[tuple[int, int], list[int]] = {}
    opaque = []
    for number, (i, _t) in enumerate(listed):
        face = scene.faces[i]
        if blends(scene.materials[face.material]):
            groups.setdefault((face.material, face.obj), []).append(number)
        else:
            opaque.append(number)
    found = [_ids(context, scene, listed, opaque)]
    for chosen in groups.values():
        found.append(_ids(context, scene, listed, chosen, behind=opaque))
    context.done()
    return np.stack(found)


def _state(scene: MesaScene) -> None:
    """The frame's state that every pass shares: viewport, depth test, no
    culling, GL_NORMALIZE, the projection and the camera's modelview."""
    from OpenGL import GL
    GL.glViewport(0, 0, scene.width, scene.height)
    GL.glClearColor(0.0, 0.0, 0.0, 0.0)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LEQUAL)
    GL.glDepthMask(GL.GL_TRUE)
    GL.glDisable(GL.GL_BLEND)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glEnable(GL.GL_NORMALIZE)
    _projection(scene)


def _ids(context: Context, scene: MesaScene, listed: list[Primitive], chosen, behind=()) -> np.ndarray:
    """The number of the nearest of the ``chosen`` primitives at each pixel
    (-1 for none), drawn unlit with depth writes, each fragment with the
    alpha the lit pass gives it (glColor4's, or the material's diffuse
    alpha) under its material's alpha test, so that what the test discards
    is not drawn; ``behind`` primitives hide them but are not drawn."""
    from OpenGL import GL
    GL.glDisable(GL.GL_LIGHTING)
    GL.glDisable(GL.GL_FOG)
    GL.glDisable(GL.GL_BLEND)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    if behind:
        GL.glColorMask(GL.GL_FALSE, GL.GL_FALSE, GL.GL_FALSE, GL.GL_FALSE)
        _draw_all(scene, listed, list(behind), lit=False)
        GL.glColorMask(GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE)
    _draw_all(scene, listed, list(chosen), lit=False)
    GL.glDisable(GL.GL_ALPHA_TEST)
    return np.rint(context.read()[..., 0].astype(np.float64) * ID_SCALE).astype(np.int64) - 1


def _fog(params) -> None:
    """GL_FOG as the scene sets it: its mode, colour, density, start and
    end, the coordinate Mesa's default (|z_eye|, GL_FRAGMENT_DEPTH), the
    factor per fragment (GL_NICEST); disabled for mode NONE."""
    from OpenGL import GL
    mode = getattr(params, "fog", "NONE")
    if mode == "NONE":
        GL.glDisable(GL.GL_FOG)
        return
    if getattr(params, "fog_coordinate", "DEPTH") != "DEPTH":
        raise ValueError("Mesa's pipeline here draws the DEPTH fog coordinate only")
    GL.glEnable(GL.GL_FOG)
    GL.glFogi(GL.GL_FOG_MODE, {"LINEAR": GL.GL_LINEAR, "EXP": GL.GL_EXP, "EXP2": GL.GL_EXP2}[mode])
    GL.glFogfv(GL.GL_FOG_COLOR, (*params.fog_color, 1.0))
    GL.glFogf(GL.GL_FOG_DENSITY, params.fog_density)
    GL.glFogf(GL.GL_FOG_START, params.fog_start)
    GL.glFogf(GL.GL_FOG_END, params.fog_end)
    GL.glFogi(GL.GL_FOG_COORDINATE_SOURCE, GL.GL_FRAGMENT_DEPTH)
    GL.glHint(GL.GL_FOG_HINT, GL.GL_NICEST)


def _draw_all(scene: MesaScene, listed: list[Primitive], chosen: list[int], lit: bool) -> None:
    """Draw the primitives numbered ``chosen`` in that order, each
    material's state set where it changes: lit (``glMaterial``, its alpha
    test, and its ``glBlendFunc`` where it blends), or as their numbers
    (the alpha test kept, the fragment's alpha carried in glColor4's)."""
    from OpenGL import GL
    current = None
    for number in chosen:
        index, triangle = listed[number]
        face = scene.faces[index]
        material = scene.materials[face.material]
        if face.material != current:
            current = face.material
            GL.glShadeModel(GL.GL_FLAT if scene.shade_models[face.material] == "FLAT" else GL.GL_SMOOTH)
            if lit:
                _material(material)
                if blends(material):
                    _blend(material)
            else:
                _alpha_test(material)
        _draw(face, triangle, material, lit, number)


def _draw(face: Face, triangle: int | None, material, lit: bool, number: int) -> None:
    """Draw one primitive: a loop triangle of ``face``, or the whole face
    for GL_FLAT (``triangle`` None) as GL drew it; lit, or unlit as its
    ``number``.  Unlit, the fragment's alpha is the one the lit pass
    gives it (glColor4's where the diffuse colour tracks it, the
    material's diffuse alpha otherwise), under the same shade model."""
    from OpenGL import GL
    tracked = "diffuse" in getattr(material, "tracked", ())
    own_alpha = float(getattr(material, "alpha", 1.0))

    def corner(k: int) -> None:
        if lit:
            GL.glColor4d(*face.colours[k], face.alpha(k))
            GL.glNormal3d(*face.normals[k])
        else:
            GL.glColor4d((number + 1) / ID_SCALE, 0.0, 0.0, face.alpha(k) if tracked else own_alpha)
        GL.glVertex3d(*face.positions[k])

    if triangle is not None:
        GL.glBegin(GL.GL_TRIANGLES)
        order: Sequence[int] = face.triangles[triangle]
    elif len(face.positions) == 3:
        GL.glBegin(GL.GL_TRIANGLES)
        order = range(3)
    elif len(face.positions) == 4:
        GL.glBegin(GL.GL_QUADS)
        order = range(4)
    else:  # GL_POLYGON's first vertex provokes: start at the last corner
        count = len(face.positions)
        GL.glBegin(GL.GL_POLYGON)
        order = [count - 1, *range(count - 1)]
    for k in order:
        corner(int(k))
    GL.glEnd()


def mesa_scene(scene) -> MesaScene:
    """The rendering meshes of ``scene``'s current view layer, face by face
    in world space, with their materials (fixed-function ones; others
    None), shade models, the lights and the camera (``vertex_adapter``
    reads them the node path's way)."""
    from devtools import vertex_adapter
    reference = vertex_adapter.vertex_scene(scene)
    faces: list[Face] = []
    for number, corners in enumerate(reference.corners):
        starts = np.nonzero(np.r_[True, corners.provoking[1:] != corners.provoking[:-1]])[0]
        ends = np.r_[starts[1:], len(corners.provoking)]
        triangles = _loop_triangles(scene, corners.name)
        alpha = np.ones(len(corners.position)) if corners.alpha is None else corners.alpha
        alpha = np.where(np.isnan(alpha), 1.0, np.clip(alpha, 0.0, 1.0))  # as the trees clamp glColor's alpha
        for face, (start, end) in enumerate(zip(starts, ends)):
            k = slice(start, end)
            faces.append(Face(corners.position[k], corners.normal[k], np.clip(corners.colour[k], 0.0, 1.0),
                              triangles[face] - start, int(corners.material_index[start]), number, alpha[k]))
    lights = reference.lights_per_material[0] if reference.lights_per_material else []
    camera = scene.camera.data
    return MesaScene(faces, reference.materials, reference.shade_models, lights, reference.scene,
                     np.asarray(reference.camera.matrix, float), np.asarray(reference.camera.frame, float),
                     reference.camera.orthographic, camera.clip_start, camera.clip_end, reference.camera.width,
                     reference.camera.height)


def _loop_triangles(scene, name: str) -> dict[int, np.ndarray]:
    """Each face's loop triangles (as corner numbers of the mesh) of the
    evaluated object ``name``."""
    import bpy
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = bpy.data.objects[name].evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        loops = np.empty(len(mesh.loop_triangles) * 3, np.int64)
        mesh.loop_triangles.foreach_get("loops", loops)
        faces = np.empty(len(mesh.loop_triangles), np.int64)
        mesh.loop_triangles.foreach_get("polygon_index", faces)
    finally:
        evaluated.to_mesh_clear()
    result: dict[int, list] = {}
    for face, triangle in zip(faces, loops.reshape(-1, 3)):
        result.setdefault(int(face), []).append(triangle)
    return {face: np.array(tris) for face, tris in result.items()}


# --------------------------------------------------------------------------
# The benchmark's limit: the same triangles from vertex arrays


def draw_arrays(context: Context, scene: MesaScene, positions: np.ndarray, normals: np.ndarray,
                indices: np.ndarray, material) -> float:
    """Seconds Mesa takes for one frame of a GL program: its state set
    (viewport, projection, lights, material), indexed triangles drawn
    (``glDrawElements``, positions and normals in world space, GL_SMOOTH)
    and the float image read back into memory the program keeps (rows as
    GL stores them)."""
    from OpenGL import GL
    positions = np.ascontiguousarray(positions, np.float32)
    normals = np.ascontiguousarray(normals, np.float32)
    indices = np.ascontiguousarray(indices, np.uint32)
    pixels = getattr(context, "pixels", None)
    if pixels is None:
        pixels = context.pixels = np.empty((context.height, context.width, 4), np.float32)
    context.current()
    start = time.perf_counter()
    GL.glViewport(0, 0, scene.width, scene.height)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glEnable(GL.GL_NORMALIZE)
    _projection(scene)
    GL.glEnable(GL.GL_LIGHTING)
    _lights(scene)
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (*scene.scene.global_ambient, 1.0))
    _material(material)
    GL.glShadeModel(GL.GL_SMOOTH)
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glVertexPointer(3, GL.GL_FLOAT, 0, positions.ctypes.data_as(ctypes.c_void_p))
    GL.glNormalPointer(GL.GL_FLOAT, 0, normals.ctypes.data_as(ctypes.c_void_p))
    GL.glDrawElements(GL.GL_TRIANGLES, indices.size, GL.GL_UNSIGNED_INT, indices.ctypes.data_as(ctypes.c_void_p))
    GL.glReadPixels(0, 0, context.width, context.height, GL.GL_RGBA, GL.GL_FLOAT,
                    pixels.ctypes.data_as(ctypes.c_void_p))
    seconds = time.perf_counter() - start
    GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
    GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
    context.done()
    return seconds
