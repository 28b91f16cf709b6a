"""Mesa's own fixed-function lighting, as a second, external oracle.

An OSMesa context with identity modelview and projection makes GL eye
space the oracle's camera space (camera at the origin looking down -Z).
Points drawn in feedback mode come back with the colour Mesa's lighting
gave them, which is compared with ``oracle.shade`` at the same point
and normal.  Needs Debian's libosmesa6 and PyOpenGL; ``available()`` says
whether they are here.
"""

from __future__ import annotations

import ctypes
import math
import os

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

POINT_TOKEN = 1793.0
_context = None


def available() -> str | None:
    """None when Mesa can be used, else why not."""
    global _context
    try:
        from OpenGL import GL, osmesa  # noqa: F401
    except Exception as error:  # noqa: BLE001 - PyOpenGL missing, or no libOSMesa: said, the tests skip
        return f"PyOpenGL with OSMesa is not available: {error}"
    if _context is None:
        try:
            _current()
        except RuntimeError as error:
            return str(error)
        from devtools.mesa_pipeline import release_current
        release_current()
        _context = True
    return None


def _current() -> None:
    """The process's OSMesa context (devtools.mesa_pipeline's) current
    again, with the default framebuffer: Blender's GPU context (the render
    engine's) takes the thread's GL while it draws."""
    from OpenGL import GL
    from devtools.mesa_pipeline import make_current
    make_current()
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)


COLOR_MATERIAL_MODES = {"AMBIENT_AND_DIFFUSE": "GL_AMBIENT_AND_DIFFUSE", "AMBIENT": "GL_AMBIENT",
                        "DIFFUSE": "GL_DIFFUSE", "SPECULAR": "GL_SPECULAR", "EMISSION": "GL_EMISSION"}


def lit_colours(points: np.ndarray, normals: np.ndarray, material, lights, scene, extent: float = 1.0,
                colours: np.ndarray | None = None) -> np.ndarray:
    """:func:`_lit_colours` with the process's OSMesa context current, and
    none after (Blender's GPU code finds the thread's GL as it left it)."""
    from devtools.mesa_pipeline import release_current
    _current()
    try:
        return _lit_colours(points, normals, material, lights, scene, extent, colours)
    finally:
        release_current()


def _lit_colours(points: np.ndarray, normals: np.ndarray, material, lights, scene, extent: float = 1.0,
                 colours: np.ndarray | None = None) -> np.ndarray:
    """Mesa's lit colour (RGB) of each point, in eye space; points must lie
    within ``extent`` of the eye on each axis (an orthographic projection
    that keeps them from being clipped: it does not enter the lighting).
    With ``colours`` (N, 3), each point's glColor, tracked as
    ``material.color_material`` says (GL_COLOR_MATERIAL)."""
    from OpenGL import GL
    from devtools.mesa_pipeline import set_light
    from OpenGL.raw.GL.VERSION.GL_1_0 import glFeedbackBuffer, glRenderMode

    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadIdentity()
    if extent != 1.0:
        GL.glOrtho(-extent, extent, -extent, extent, -extent, extent)
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadIdentity()
    GL.glEnable(GL.GL_LIGHTING)
    GL.glShadeModel(GL.GL_SMOOTH)
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (*scene.global_ambient, 1.0))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, int(scene.local_viewer))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, 0)
    face = GL.GL_FRONT_AND_BACK
    GL.glMaterialfv(face, GL.GL_AMBIENT, (*material.ambient, 1.0))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, (*material.diffuse, 1.0))
    GL.glMaterialfv(face, GL.GL_SPECULAR, (*material.specular, 1.0))
    GL.glMaterialfv(face, GL.GL_EMISSION, (*material.emission, 1.0))
    GL.glMaterialf(face, GL.GL_SHININESS, material.shininess)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    if colours is not None and material.color_material in COLOR_MATERIAL_MODES:
        GL.glColorMaterial(face, getattr(GL, COLOR_MATERIAL_MODES[material.color_material]))
        GL.glEnable(GL.GL_COLOR_MATERIAL)
    for index in range(8):
        GL.glDisable(GL.GL_LIGHT0 + index)
    for index, light in enumerate(lights):  # the matrices are in eye space already
        m = np.asarray(light.matrix, float)
        set_light(index, light, m[:3, 3], m[:3, 2] / np.linalg.norm(m[:3, 2]))
    size = 8 * len(points) + 16
    feedback = (ctypes.c_float * size)()
    glFeedbackBuffer(size, GL.GL_3D_COLOR, feedback)
    glRenderMode(GL.GL_FEEDBACK)
    GL.glBegin(GL.GL_POINTS)
    for index, (p, n) in enumerate(zip(points, normals)):
        if colours is not None:
            GL.glColor3f(*colours[index])
        GL.glNormal3f(*n)
        GL.glVertex3f(*p)
    GL.glEnd()
    count = glRenderMode(GL.GL_RENDER)
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    values = np.frombuffer(feedback, np.float32, count).reshape(-1, 8)
    if len(values) != len(points) or not np.all(values[:, 0] == POINT_TOKEN):
        raise RuntimeError(f"Mesa returned {len(values)} of {len(points)} points")
    return values[:, 4:7].astype(float)


def run_fragment(prelude: str, lines: list[str], result: str) -> np.ndarray:
    """:func:`_run_fragment` with the process's OSMesa context current, and
    none after."""
    from devtools.mesa_pipeline import release_current
    _current()
    try:
        return _run_fragment(prelude, lines, result)
    finally:
        release_current()


def _run_fragment(prelude: str, lines: list[str], result: str) -> np.ndarray:
    """The RGB that a GLSL fragment shader computing ``result`` (from the
    declarations ``lines``, with ``prelude``'s functions) writes, read back
    as float from a one-pixel float framebuffer in Mesa."""
    from OpenGL import GL
    from OpenGL.GL import shaders
    source = "\n".join(["#version 130", prelude, "void main()", "{", *lines,
                        f"    gl_FragColor = vec4({result}, 1.0);", "}"])
    program = shaders.compileProgram(shaders.compileShader(source, GL.GL_FRAGMENT_SHADER))
    framebuffer, texture = GL.glGenFramebuffers(1), GL.glGenTextures(1)
    try:
        GL.glBindTexture(GL.GL_TEXTURE_2D, texture)
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA32F, 1, 1, 0, GL.GL_RGBA, GL.GL_FLOAT, None)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, framebuffer)
        GL.glFramebufferTexture2D(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_TEXTURE_2D, texture, 0)
        GL.glViewport(0, 0, 1, 1)
        GL.glDisable(GL.GL_LIGHTING)
        # Nothing after the shader may change its pixel, whatever an earlier
        # test left in the shared context (an alpha test, blending, a scissor).
        for test in (GL.GL_ALPHA_TEST, GL.GL_BLEND, GL.GL_DEPTH_TEST, GL.GL_STENCIL_TEST, GL.GL_SCISSOR_TEST):
            GL.glDisable(test)
        GL.glColorMask(GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE)
        GL.glUseProgram(program)
        GL.glBegin(GL.GL_TRIANGLES)
        for x, y in ((-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0)):
            GL.glVertex2f(x, y)
        GL.glEnd()
        pixel = GL.glReadPixels(0, 0, 1, 1, GL.GL_RGBA, GL.GL_FLOAT)
    finally:
        GL.glUseProgram(0)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        GL.glDeleteFramebuffers(1, [framebuffer])
        GL.glDeleteTextures([texture])
        GL.glDeleteProgram(program)
    return np.frombuffer(np.asarray(pixel, np.float32).tobytes(), np.float32)[:3].astype(float)

# --------------------------------------------------------------------------
# Random cases and eye space, for the tests that compare with Mesa

# Mesa evaluates in float32 (llvmpipe), with its own pow.
TOLERANCE = 2e-4


def random_light(rng, kind):
    from bl_ext.user_default.fixed_function.core.lighting import LightParams
    axis = rng.normal(0, 1, 3)
    axis /= np.linalg.norm(axis)
    helper = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    helper /= np.linalg.norm(helper)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = helper, np.cross(axis, helper), axis
    m[:3, 3] = rng.uniform(-1.5, 1.5, 3)
    if kind == "SPOT":  # aim roughly at the points
        to_centre = -m[:3, 3] / np.linalg.norm(m[:3, 3])
        m[:3, 2] = -to_centre
    def colour():
        return tuple(rng.uniform(0, 1, 3))

    return LightParams(f"l{kind}", kind=kind, ambient=colour() if rng.random() < 0.5 else (0, 0, 0),
                       diffuse=colour(), specular=colour(), constant_attenuation=rng.uniform(0.2, 1.5),
                       linear_attenuation=rng.uniform(0, 1), quadratic_attenuation=rng.uniform(0, 1),
                       spot_cutoff=math.radians(rng.uniform(10, 90)), spot_exponent=rng.uniform(0, 64),
                       matrix=tuple(map(tuple, m)))


def random_case(seed, shininess_choices=(1.0, 8.0, 40.0, 128.0)):
    """A random GL material, scene, 1 to 3 lights and 400 points and normals in eye space."""
    from bl_ext.user_default.fixed_function.core.lighting import MaterialParams, SceneParams
    rng = np.random.default_rng(seed)
    material = MaterialParams("m", model="BLINN_PHONG", ambient=tuple(rng.uniform(0, 0.5, 3)),  # GL's own model
                              diffuse=tuple(rng.uniform(0, 1, 3)), specular=tuple(rng.uniform(0, 1, 3)),
                              emission=tuple(rng.uniform(0, 0.2, 3)), shininess=float(rng.choice(shininess_choices)))
    scene = SceneParams(global_ambient=tuple(rng.uniform(0, 0.3, 3)), local_viewer=bool(seed % 2),
                        two_sided=False, clamp=True)
    lights = [random_light(rng, kind) for kind in ("DIRECTIONAL", "POINT", "SPOT")[: 1 + seed % 3]]
    points = rng.uniform(-0.6, 0.6, (400, 3))
    normals = rng.normal(0, 1, (400, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return material, scene, lights, points, normals


def eye_matrix(matrix, camera) -> tuple:
    """A world matrix in the eye space of ``camera`` (its world matrix)."""
    return tuple(map(tuple, np.linalg.inv(camera) @ np.asarray(matrix, float)))

