"""quadprobe's quadric engine: geometry, camera, reference kernel, orientation, probes."""
