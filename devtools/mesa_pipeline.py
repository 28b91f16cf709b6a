"""Mesa's own fixed-function pipeline drawing a Blender scene (tests and
the benchmark only: not shipped).

OSMesa through PyOpenGL, with GL 2.1's own state and nothing of the
engine's: ``glLight`` (positions given under the camera's modelview, so GL
moves them to eye space itself), ``glMaterial``, ``glLightModel`` (global
ambient, local viewer, two-sided, separate specular), ``glShadeModel``,
``glColorMaterial`` with ``glColor`` per vertex, ``GL_NORMALIZE``, the
projection by ``glFrustum``/``glOrtho`` from the camera's view frame, and
the colour read back from a float framebuffer.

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

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

COLOR_MATERIAL_MODES = {"AMBIENT_AND_DIFFUSE": "GL_AMBIENT_AND_DIFFUSE", "AMBIENT": "GL_AMBIENT",
                        "DIFFUSE": "GL_DIFFUSE", "SPECULAR": "GL_SPECULAR", "EMISSION": "GL_EMISSION"}
ALPHA_FUNCTIONS = {name: "GL_" + name for name in
                   ("NEVER", "LESS", "EQUAL", "LEQUAL", "GREATER", "NOTEQUAL", "GEQUAL", "ALWAYS")}
MAX_LIGHTS = 8
#: Primitive numbers are drawn as colours (number + 1) / 2^20, exact in a
#: float framebuffer (GL clamps an unlit colour to [0, 1]).
ID_SCALE = float(2 ** 20)


@dataclass
class Face:
    """One face in world space: corner positions, unit normals and
    current colours (K, 3) each, its loop triangles as corner numbers
    (T, 3), and which material and object it belongs to."""

    positions: np.ndarray
    normals: np.ndarray
    colours: np.ndarray
    triangles: np.ndarray
    material: int
    obj: int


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
    from OpenGL import GL
    face = GL.GL_FRONT_AND_BACK
    GL.glMaterialfv(face, GL.GL_AMBIENT, (*material.ambient, 1.0))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, (*material.diffuse, getattr(material, "alpha", 1.0)))
    GL.glMaterialfv(face, GL.GL_SPECULAR, (*(material.specular if material.model != "LAMBERT" else (0, 0, 0)), 1.0))
    GL.glMaterialfv(face, GL.GL_EMISSION, (*material.emission, 1.0))
    GL.glMaterialf(face, GL.GL_SHININESS, material.shininess)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    function = getattr(material, "alpha_test", "NONE")
    if function in ALPHA_FUNCTIONS:
        GL.glAlphaFunc(getattr(GL, ALPHA_FUNCTIONS[function]), material.alpha_reference)
        GL.glEnable(GL.GL_ALPHA_TEST)
    else:
        GL.glDisable(GL.GL_ALPHA_TEST)
    if material.color_material in COLOR_MATERIAL_MODES:
        GL.glColorMaterial(face, getattr(GL, COLOR_MATERIAL_MODES[material.color_material]))
        GL.glEnable(GL.GL_COLOR_MATERIAL)


def render(context: Context, scene: MesaScene) -> tuple[np.ndarray, np.ndarray, list, float]:
    """Mesa's image of ``scene`` (H, W, 4, row 0 at the top), the number
    of the primitive covering each pixel (-1 for none), each primitive as
    (face, loop triangle of the face or None for a whole GL_FLAT face),
    and the seconds the lit pass took."""
    from OpenGL import GL
    import oracle
    context.current()
    GL.glViewport(0, 0, scene.width, scene.height)
    GL.glClearColor(0.0, 0.0, 0.0, 0.0)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LEQUAL)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glEnable(GL.GL_NORMALIZE)
    _projection(scene)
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
    for number, material in enumerate(scene.materials):
        faces = [f for f in scene.faces if f.material == number]
        if material is None or not faces:
            continue
        _material(material)
        _draw(faces, scene.shade_models[number], lit=True)
    GL.glFinish()
    seconds = time.perf_counter() - start
    image = context.read()
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glDisable(GL.GL_LIGHTING)
    GL.glDisable(GL.GL_FOG)
    GL.glDisable(GL.GL_ALPHA_TEST)
    GL.glDisable(GL.GL_ALPHA_TEST)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    GL.glShadeModel(GL.GL_FLAT)
    counter, primitives = 0, []
    for number, material in enumerate(scene.materials):
        faces = [i for i, f in enumerate(scene.faces) if f.material == number]
        if material is None or not faces or not oracle.passes_alpha_test(material):  # discarded: not drawn
            continue
        counter = _draw([scene.faces[i] for i in faces], scene.shade_models[number], lit=False, first_id=counter)
        for i in faces:
            primitives += [(i, None)] if scene.shade_models[number] == "FLAT" else \
                [(i, t) for t in range(len(scene.faces[i].triangles))]
    ids = np.rint(context.read()[..., 0].astype(np.float64) * ID_SCALE).astype(np.int64) - 1
    context.done()
    return image, ids, primitives, seconds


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


def _draw(faces: list[Face], shade_model: str, lit: bool, first_id: int = 0) -> int:
    """Draw ``faces`` (lit, or as their primitive numbers from
    ``first_id``); the next free number."""
    from OpenGL import GL
    number = first_id
    if lit:
        GL.glShadeModel(GL.GL_FLAT if shade_model == "FLAT" else GL.GL_SMOOTH)

    def corner(face: Face, k: int) -> None:
        if lit:
            GL.glColor3d(*face.colours[k])
            GL.glNormal3d(*face.normals[k])
        GL.glVertex3d(*face.positions[k])

    if shade_model != "FLAT":
        GL.glBegin(GL.GL_TRIANGLES)
        for face in faces:
            for triangle in face.triangles:
                if not lit:
                    GL.glColor3f((number + 1) / ID_SCALE, 0.0, 0.0)
                for k in triangle:
                    corner(face, k)
                number += 1
        GL.glEnd()
        return number
    for face in faces:
        count = len(face.positions)
        if not lit:
            GL.glColor3f((number + 1) / ID_SCALE, 0.0, 0.0)
        if count == 3:
            GL.glBegin(GL.GL_TRIANGLES)
            order = range(3)
        elif count == 4:
            GL.glBegin(GL.GL_QUADS)
            order = range(4)
        else:  # GL_POLYGON's first vertex provokes: start at the last corner
            GL.glBegin(GL.GL_POLYGON)
            order = [count - 1, *range(count - 1)]
        for k in order:
            corner(face, k)
        GL.glEnd()
        number += 1
    return number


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
        for face, (start, end) in enumerate(zip(starts, ends)):
            k = slice(start, end)
            faces.append(Face(corners.position[k], corners.normal[k], np.clip(corners.colour[k], 0.0, 1.0),
                              triangles[face] - start, int(corners.material_index[start]), number))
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
