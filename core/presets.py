"""The classic OpenGL material table (ambient, diffuse, specular, shininess),
as published with the OpenGL teapots sample and reproduced in many course
notes; GL shininess is the table's fraction times 128."""

from __future__ import annotations

from .lighting import MaterialParams

# name: (ambient, diffuse, specular, shininess fraction)
_TABLE = {
    "emerald": ((0.0215, 0.1745, 0.0215), (0.07568, 0.61424, 0.07568), (0.633, 0.727811, 0.633), 0.6),
    "jade": ((0.135, 0.2225, 0.1575), (0.54, 0.89, 0.63), (0.316228, 0.316228, 0.316228), 0.1),
    "obsidian": ((0.05375, 0.05, 0.06625), (0.18275, 0.17, 0.22525), (0.332741, 0.328634, 0.346435), 0.3),
    "pearl": ((0.25, 0.20725, 0.20725), (1.0, 0.829, 0.829), (0.296648, 0.296648, 0.296648), 0.088),
    "ruby": ((0.1745, 0.01175, 0.01175), (0.61424, 0.04136, 0.04136), (0.727811, 0.626959, 0.626959), 0.6),
    "turquoise": ((0.1, 0.18725, 0.1745), (0.396, 0.74151, 0.69102), (0.297254, 0.30829, 0.306678), 0.1),
    "brass": ((0.329412, 0.223529, 0.027451), (0.780392, 0.568627, 0.113725),
              (0.992157, 0.941176, 0.807843), 0.21794872),
    "bronze": ((0.2125, 0.1275, 0.054), (0.714, 0.4284, 0.18144), (0.393548, 0.271906, 0.166721), 0.2),
    "chrome": ((0.25, 0.25, 0.25), (0.4, 0.4, 0.4), (0.774597, 0.774597, 0.774597), 0.6),
    "copper": ((0.19125, 0.0735, 0.0225), (0.7038, 0.27048, 0.0828), (0.256777, 0.137622, 0.086014), 0.1),
    "gold": ((0.24725, 0.1995, 0.0745), (0.75164, 0.60648, 0.22648), (0.628281, 0.555802, 0.366065), 0.4),
    "silver": ((0.19225, 0.19225, 0.19225), (0.50754, 0.50754, 0.50754), (0.508273, 0.508273, 0.508273), 0.4),
    "black plastic": ((0.0, 0.0, 0.0), (0.01, 0.01, 0.01), (0.5, 0.5, 0.5), 0.25),
    "cyan plastic": ((0.0, 0.1, 0.06), (0.0, 0.50980392, 0.50980392), (0.50196078, 0.50196078, 0.50196078), 0.25),
    "green plastic": ((0.0, 0.0, 0.0), (0.1, 0.35, 0.1), (0.45, 0.55, 0.45), 0.25),
    "red plastic": ((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.7, 0.6, 0.6), 0.25),
    "white plastic": ((0.0, 0.0, 0.0), (0.55, 0.55, 0.55), (0.7, 0.7, 0.7), 0.25),
    "yellow plastic": ((0.0, 0.0, 0.0), (0.5, 0.5, 0.0), (0.6, 0.6, 0.5), 0.25),
    "black rubber": ((0.02, 0.02, 0.02), (0.01, 0.01, 0.01), (0.4, 0.4, 0.4), 0.078125),
    "cyan rubber": ((0.0, 0.05, 0.05), (0.4, 0.5, 0.5), (0.04, 0.7, 0.7), 0.078125),
    "green rubber": ((0.0, 0.05, 0.0), (0.4, 0.5, 0.4), (0.04, 0.7, 0.04), 0.078125),
    "red rubber": ((0.05, 0.0, 0.0), (0.5, 0.4, 0.4), (0.7, 0.04, 0.04), 0.078125),
    "white rubber": ((0.05, 0.05, 0.05), (0.5, 0.5, 0.5), (0.7, 0.7, 0.7), 0.078125),
    "yellow rubber": ((0.05, 0.05, 0.0), (0.5, 0.5, 0.4), (0.7, 0.7, 0.04), 0.078125),
}

PRESETS: dict[str, MaterialParams] = {
    name: MaterialParams(name=name, model="BLINN_PHONG", ambient=a, diffuse=d, specular=s, shininess=f * 128.0)
    for name, (a, d, s, f) in _TABLE.items()
}


def preset(name: str) -> MaterialParams:
    key = name.strip().lower().replace("_", " ").replace("-", " ")
    if key not in PRESETS:
        raise KeyError(f"unknown material preset {name!r}; known: {', '.join(sorted(PRESETS))}")
    return PRESETS[key]


def from_principled(base_colour, specular_level: float, roughness: float,
                    ambient_share: float = 0.25) -> MaterialParams:
    """A GL material approximating a Principled BSDF.

    Diffuse is the base colour and ambient a quarter of it (``ambient_share``);
    the specular colour is grey, 2 x Specular IOR Level x (1 - roughness)
    (level 0.5, Blender's default, gives 1 for a smooth surface); shininess
    maps roughness r through the Blinn-Phong / Beckmann correspondence
    n = 2 / a^2 - 2 with a = r^2, kept within GL's [1, 128]."""
    r = min(max(float(roughness), 0.0), 1.0)
    level = min(max(float(specular_level), 0.0), 1.0)
    red, green, blue = (min(max(float(c), 0.0), 1.0) for c in base_colour[:3])
    colour = (red, green, blue)
    alpha = max(r * r, 1e-4)
    shininess = min(max(2.0 / (alpha * alpha) - 2.0, 1.0), 128.0)
    grey = min(2.0 * level * (1.0 - r), 1.0)
    ambient = (ambient_share * red, ambient_share * green, ambient_share * blue)
    return MaterialParams(name="converted", model="BLINN_PHONG", ambient=ambient, diffuse=colour,
                          specular=(grey, grey, grey), shininess=shininess)


__all__ = ["PRESETS", "preset", "from_principled"]
