"""Step-over trajectory planning (foot and waist polynomials through control points)."""
