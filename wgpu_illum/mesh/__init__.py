"""Meshes: data, normals, primitives, file loaders, light-map uvs. Imports only the core."""
