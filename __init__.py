"""Fixed Function: OpenGL fixed-function lighting as shader node groups,
and the classic camera navigation modes."""


def register() -> None:
    from . import addon
    addon.register()


def unregister() -> None:
    from . import addon
    addon.unregister()
