"""Oracles: slow, obviously-correct NumPy twins of the kernels (the reference rasterizer and the
float64 shading) that the tests and the accuracy study compare the fast path against."""
