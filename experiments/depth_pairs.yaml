# The depth_pairs task: two points of a surface, A and B, blink in turn; the observer says which
# is closer (keys 1 or A, 2 or B). Every pair of the egg's probes is shown in both orders. The
# egg is grid.yaml's, so `quadprobe demo --task depth_pairs` can set the depth order recovered
# from the choices against a gauge-figure reconstruction of the same surface.
schema_version: 1
name: depthpairs
seed: 20261217
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  refresh_hz: 60
  eye_offset_px: [0, 0]
  calibration: {eotf: sRGB}
  max_luminance_cd_m2: 100
  background_luminance: 0.05
scenes:
  - id: egg
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [240, 180, 150]
        rotate_deg: [[z, 30], [x, 10]]
        translate_px: [0, 0, 2400]
        material: {albedo: 0.8}
probes:
  # points of the egg on a coarse lattice (inside the 50 px lattice of grid.yaml's gauge probes)
  - {id: egg, scene: egg, grid: {spacing_px: 70, margin_px: 40, pattern: hex}}
# `pairs: {sample: N}` in design would show N pairs drawn from the 136 instead of all of them
design: {task: depth_pairs, repetitions: 1, order: random, practice_trials: 4, break_every: 80}
trial:
  blank_s: 0.3
  probe: {blink_hz: 3.0, radius_px: 4, duration_s: 1.0}
output: {dir: data}
