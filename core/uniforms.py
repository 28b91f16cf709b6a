"""The numbers a program reads, laid out in one uniform buffer.

A program's number and frame inputs (``core.plan``: colour products,
attenuation, the spot's cutoff and exponent, shininess, the base colour,
each light's position and axis) live in a block of ``vec4`` rows, the
std140 layout every GLSL implementation reads alike: each colour or
vector takes the ``xyz`` of a row of its own, each float the free ``w``
of one of them, or a lane of a row of floats.  Writing new numbers into
the block changes an image, never its program, as Mesa's fixed-function
programs read their state from parameters.

Push constants hold at most 128 bytes; a uniform buffer at least 16 KiB
on every GL implementation (``GL_MAX_UNIFORM_BLOCK_SIZE``), which is the
budget here: :data:`MAX_ROWS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from .plan import FLOAT, Input

#: 16 KiB, the smallest uniform block every GL implementation must allow.
MAX_ROWS = 16384 // 16
LANES = "xyzw"


@dataclass(frozen=True)
class UniformLayout:
    """Where each input lives: name -> (row, first lane, lane count)."""

    places: Mapping[str, tuple[int, int, int]]
    rows: int

    @property
    def size(self) -> int:
        """Bytes of the block (at least one row: GL has no empty block)."""
        return 16 * max(self.rows, 1)

    def expression(self, name: str, block: str) -> str:
        """The GLSL expression reading input ``name`` from the ``vec4``
        array ``block`` ("u.v[3].xyz", "u.v[3].w")."""
        row, lane, count = self.places[name]
        return f"{block}[{row}].{LANES[lane:lane + count]}"

    def pack(self, values: Mapping[str, Any]) -> np.ndarray:
        """The block's contents (rows, 4) in float32 with ``values`` (by
        input name, floats or 3-tuples) in their places, each within
        float32's range (Blender keeps an infinite setting as the largest
        float); an input without a value is zero."""
        data = np.zeros(max(self.rows, 1) * 4, np.float64)
        for name, (row, lane, count) in self.places.items():
            if name in values:
                value = values[name]
                start = 4 * row + lane
                if isinstance(value, (int, float)):
                    data[start] = value
                else:
                    data[start:start + count] = np.asarray(value, np.float64).reshape(-1)[:count]
        largest = float(np.finfo(np.float32).max)
        return np.clip(data, -largest, largest).astype(np.float32).reshape(-1, 4)  # one clip: every frame packs


def layout(inputs: Iterable[Input]) -> UniformLayout:
    """The rows of ``inputs`` (each name once): vectors and colours each a
    row's ``xyz``, floats in the vector rows' ``w`` first, then four to a
    row."""
    vectors: list[str] = []
    floats: list[str] = []
    seen: set[str] = set()
    for item in inputs:
        if item.name in seen:
            continue
        seen.add(item.name)
        (floats if item.type == FLOAT else vectors).append(item.name)
    places: dict[str, tuple[int, int, int]] = {name: (row, 0, 3) for row, name in enumerate(vectors)}
    lanes = [(row, 3) for row in range(len(vectors))]
    rows = len(vectors)
    for index, name in enumerate(floats):
        if index < len(lanes):
            places[name] = (*lanes[index], 1)
        else:
            extra = index - len(lanes)
            places[name] = (rows + extra // 4, extra % 4, 1)
    rows += -(-max(len(floats) - len(lanes), 0) // 4)
    return UniformLayout(places, rows)
