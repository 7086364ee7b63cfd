"""The scene model: dataclasses, the file reader, validation and scene file I/O. Imports only the core."""
