"""Blender-free core: lighting state and key, the NumPy oracle."""
