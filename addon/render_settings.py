"""Fixed-function render settings: GL's image at GL's cost.

Fixed-function lighting is evaluated once per shading point and is noise
free, so path tracing's defaults only cost time: 4096 adaptive samples and
denoising took 156 s for a 1080p still that one sample renders in 2 s.
One sample at the pixel centre is exactly GL (aliased like GL); more
samples antialias over the pixel, like GL multisampling.  GL colours are
display values, so the view transform must leave them alone: under AgX a
white surface comes out 0.77.
"""

from __future__ import annotations

import bpy

#: A box this narrow puts Cycles' one sample at the pixel centre.
CENTRE_FILTER_WIDTH = 0.01


def apply(scene: bpy.types.Scene, samples: int = 1) -> None:
    """Give ``scene`` the fixed-function settings (both engines): ``samples``
    per pixel, at pixel centres for one, no adaptive sampling, denoising or
    bounces, every blended layer drawn, persistent data across frames, the
    Standard view transform."""
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    cycles = scene.cycles
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.max_bounces = 0
    # Past its minimum Cycles stops transparent paths at random (Russian
    # roulette): at one sample, noise over blended surfaces, not GL's blend.
    cycles.min_transparent_bounces = cycles.transparent_max_bounces
    cycles.pixel_filter_type = "BOX"
    cycles.filter_width = CENTRE_FILTER_WIDTH if samples == 1 else 1.0
    scene.eevee.taa_render_samples = samples
    scene.fixed_function_render.samples = samples
    scene.render.filter_size = 0.0 if samples == 1 else 1.0
    # EEVEE packs normals into 10 bits by default: sharp highlights move by 1e-2.
    scene.render.use_high_quality_normals = True
    scene.render.use_persistent_data = True
    scene.render.dither_intensity = 0.0
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    view.use_curve_mapping = False


def colour_note(scene: bpy.types.Scene) -> str | None:
    """What in the scene's colour management will change GL colours, as one
    line for the panel; None when they reach the display as GL computed them."""
    view = scene.view_settings
    changes = []
    if view.view_transform != "Standard":
        changes.append(f"the {view.view_transform} view transform")
    if view.look != "None":
        changes.append(f"the look {view.look!r}")
    if view.exposure != 0.0:
        changes.append(f"exposure {view.exposure:g}")
    if view.gamma != 1.0:
        changes.append(f"gamma {view.gamma:g}")
    if view.use_curve_mapping:
        changes.append("curves")
    if not changes:
        return None
    text = ", ".join(changes)
    return f"{text[0].upper()}{text[1:]} will change GL colours"


def settings_summary(scene: bpy.types.Scene) -> dict:
    """The settings a batch render used, for its JSON summary."""
    cycles = scene.cycles
    engine = scene.render.engine
    return {"engine": engine,
            "samples": {"CYCLES": cycles.samples, "FIXED_FUNCTION": scene.fixed_function_render.samples}.get(
                engine, scene.eevee.taa_render_samples),
            "adaptive_sampling": cycles.use_adaptive_sampling, "denoising": cycles.use_denoising,
            "max_bounces": cycles.max_bounces, "persistent_data": scene.render.use_persistent_data,
            "view_transform": scene.view_settings.view_transform, "look": scene.view_settings.look}
