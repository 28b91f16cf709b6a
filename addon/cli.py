"""``blender -c fixed_function ...``: the batch command, shipped with the
extension, so a farm with Blender and the extension zip (not this
repository) can batch-render (see ``batch``)."""

import bpy

from . import batch

COMMAND = "fixed_function"
_handle = None


def execute(argv: list[str]) -> int:
    """What Blender runs for ``-c fixed_function``: the arguments after it;
    the exit status."""
    return batch.main(argv)


def register() -> None:
    """Blender looks ``-c`` commands up among those registered at start-up:
    the enabled extension registers its own."""
    global _handle
    _handle = bpy.utils.register_cli_command(COMMAND, execute)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
