"""Distributed rendering on Dask: the tasks workers run (worker), connecting to or starting a
cluster (cluster) and the client-side driver that submits scenes, collects encoded images and
survives lost workers (run). Imported only when a command is given --workers, --scheduler,
--scheduler-file or RASTER_SCHEDULER; the rasterizer core never imports it."""
