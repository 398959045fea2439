"""The GLSL renderer: OpenGL contexts, shader specialisation, and the per-pixel kernel on the GPU."""
