"""Design maps: the certified max_cusps over a plane of two design parameters (``explore map``)."""
