"""Front end: clip + triangle setup (outcodes, Sutherland-Hodgman, fixed-point edge equations)
and binning of the setup entries into tiles."""
