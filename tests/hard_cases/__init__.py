"""Named hard cases for the rasterizer (see README.md in this folder)."""
