"""The GLSL renderer: OpenGL contexts, shader specialisation, the per-pixel kernel."""
