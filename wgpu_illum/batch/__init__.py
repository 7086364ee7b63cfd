"""Many frames: sweep files, the local and Ray executors, the batch folder (frames, manifest, resume)."""
