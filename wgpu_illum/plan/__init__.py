"""The frame plan: a Scene turned into per-object records, meshes and maps ready for upload (no GPU). Imports the core, scene, mesh and images."""
