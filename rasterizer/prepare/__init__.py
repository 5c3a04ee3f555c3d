"""Prepare: a loaded scene -> the static data every frame reads (the effect set, world-space vertex
arrays, tessellation, tangent frames, material plans and the flat tables the tile loop reads)."""
