"""The GPU side: context, shader assembly, pipelines, resources, frame encoding and readback. Imports the layers below it, never the tools above."""
