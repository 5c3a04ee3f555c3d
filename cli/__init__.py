"""The `raster` command line (click).  Entry point: ``cli.main:main``."""
