"""The certified analysis of one design: the cusps of a slice (``cusp``), the discriminant
variety with respect to rho1 (``discriminant``), the change of count across each DV point
(``crossing``), the count on every interval (``counting``: ``analyze``), and how other code
reads a count ladder (``ladder``)."""
