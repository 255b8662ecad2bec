"""Reading logs: formats, channel names and units, checks, cleaning and resampling."""
