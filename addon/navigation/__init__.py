"""The bpy adapters of camera navigation: :mod:`.state` keeps a camera's
navigation state in its custom properties and :mod:`.session` drives one
modal navigation on the camera or a viewport view.  The controllers they
drive live in ``core.navigation`` and import no bpy."""
