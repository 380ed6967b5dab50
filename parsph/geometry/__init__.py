"""Geometry tools without physics: surface meshes and which lattice points they enclose."""
