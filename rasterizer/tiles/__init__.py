"""Per-tile work: the one parallel loop over tiles (coverage and depth, listing, interpolation,
texture lookups, shading and lights, resolve, 8-bit encode) and the visibility buffer it writes."""
