"""Image files on the CPU: decoding textures and environments, writing PNG and EXR outputs. Imports only the core."""
