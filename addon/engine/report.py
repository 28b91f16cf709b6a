"""The engine's report: one line per problem, the programs it compiled and
where a frame's time went, kept for the panel and the tests and sent to
Blender's report (the console, the status bar)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class EngineReport:
    """What the last frame said: problems (one line each), the programs it
    compiled (a readable key, seconds), and its timings (seconds, counts)."""

    problems: list[str] = field(default_factory=list)
    compiled: list[tuple[str, float]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def lines(self) -> list[str]:
        lines = list(self.problems)
        lines += [f"compiled the program for {name} in {seconds * 1e3:.1f} ms" for name, seconds in self.compiled]
        return lines


last_report = EngineReport()


#: The longest light list a compile line spells out; longer ones are counted.
LIGHTS_SPELLED = 48


def describe(key) -> str:
    """A draw key in a few words, one short line however many lights:
    "SMOOTH Blinn-Phong, 3 lights (2 Point Att A D S-Blinn, Sun D)", or
    "PIXEL Phong, 100 lights of 7 kinds" where the kinds would run long,
    then what else makes its program one of its own ("fog linear",
    "alpha test gequal", "blend alpha", ...)."""
    material = key.material
    kinds: dict[str, int] = {}
    for light in material.lights:
        kinds[light.code] = kinds.get(light.code, 0) + 1
    spelled = ", ".join(code if count == 1 else f"{count} {code}" for code, count in kinds.items())
    count = len(material.lights)
    if not kinds:
        lights = "no light"
    elif len(spelled) <= LIGHTS_SPELLED:
        lights = f"{count} light{'s' if count != 1 else ''} ({spelled})"
    else:
        lights = f"{count} lights of {len(kinds)} kinds"
    extras = [word for word, on in (("two-sided", material.two_sided), ("local viewer", material.local_viewer),
                                    (f"glColor {key.colour.lower()}", bool(key.colour)),
                                    (f"texture {material.texture.lower()}" + ("" if key.texture else " (none drawn)"),
                                     material.texture != "NONE"),
                                    ("separate specular", key.separate or material.separate_specular),
                                    (f"fog {material.fog.lower()}", material.fog != "NONE"),
                                    (f"alpha test {material.alpha_test.lower()}", material.alpha_test != "NONE"),
                                    (f"blend {material.blend.lower()}", material.blend != "OPAQUE")) if on]
    return f"{key.shading} {material.model.replace('_', '-').title()}, {lights}" + \
        (f", {', '.join(extras)}" if extras else "")
