"""The shared core: errors, the GPU struct layouts, camera and transform math, definitions both the GPU path and the float64 twin use. Imports nothing else of the package."""
