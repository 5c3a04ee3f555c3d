"""The frame: the pipeline driver (front end + tile loop), shadow maps, pooled frame buffers, the
Renderer and the Frame it returns, image output and the cold-start compile helper."""
