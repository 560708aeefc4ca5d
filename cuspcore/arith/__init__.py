"""Arithmetic the certified steps are made of: exact rationals and their parsing (``exact``),
arb balls and working precisions (``balls``), rigorous enclosures of polynomials over boxes
(``enclosure``), the Krawczyk operator (``krawczyk``), and float evaluation for steering and
display (``floats``).  Knows nothing of robots."""
