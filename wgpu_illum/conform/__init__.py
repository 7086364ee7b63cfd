"""Conformance: the GPU against the float64 twin (reports, suites, hard cases, the OpenGL reference). A tool on top of the renderer."""
