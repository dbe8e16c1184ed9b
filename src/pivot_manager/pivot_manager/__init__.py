"""Pivoting manipulation of a large box with both hands: sequencing and service."""
