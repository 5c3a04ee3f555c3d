"""Assets: triangle meshes (containers, primitives, mesh files and their on-disk cache) and textures
(image files, procedural patterns, mip chains and the NumPy reference sampler). Built on the core."""
