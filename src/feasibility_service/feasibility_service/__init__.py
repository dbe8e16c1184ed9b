"""Feasibility of stepping over a box obstacle (Guan et al. 2005): optimisation, database, service."""
