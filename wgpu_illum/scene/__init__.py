"""The scene model, in layers: declaration (the one declaration of the file format), model (the dataclasses),
read (plain data -> dataclasses), validate (field and cross-field checks), files (load_scene: file checks),
paths (path policy, restricted mode), schema (JSON Schema and the doc's tables).  Imports only the core."""
