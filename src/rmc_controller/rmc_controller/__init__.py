"""Resolved Momentum Control whole-body controller on OSQP with hand impedance."""
