"""The radiosity light-map baker: texels on the light-map uvs (texels.py), the GPU gathering with
ray-cast form factors and direct light (gather.py), the scene in and the maps and scene file out
(run.py)."""
