# Binocular stereo on a mirror stereoscope (side by side: the left half of the display for the
# left eye): a random-dot saddle lit evenly, so that only disparity shows its shape (a
# random-dot stereogram), and a shaded egg with both shading and disparity, each probed on a
# hex grid. `quadprobe render experiments/stereo.yaml --scene saddle --png frame.png` draws the
# display frame, `--eye left` one eye; `quadprobe probes` lists each probe's disparities;
# `quadprobe run` and `simulate` run sessions with the probe and gauge drawn in depth.
schema_version: 1
name: stereo
seed: 20261215
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  refresh_hz: 60
  calibration: {eotf: sRGB}
  max_luminance_cd_m2: 100
  background_luminance: 0.05
  stereo: {mode: side_by_side, interocular_cm: 6.3}
scenes:
  - id: saddle
    light: {ambient: 1.0, intensity: 0.0}
    surfaces:
      - type: hyperbolic_paraboloid
        semi_axes_px: [160, 160]
        depth_scale_px: 120
        rotate_deg: [[x, -30]]
        translate_px: [0, 0, 2150]
        clip: {u: [-200, 200], v: [-200, 200]}
        material: {albedo: 0.8}
        texture: {kind: random_dots, size_px: 9, dot_radius_px: 3, contrast: 0.9, seed: 1}
  - id: egg
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [180, 135, 110]
        rotate_deg: [[z, 30], [x, 10]]
        translate_px: [0, 0, 2300]
        material: {albedo: 0.8}
probes:
  - {id: saddle, scene: saddle, grid: {spacing_px: 50, margin_px: 20, pattern: hex}}
  - {id: egg, scene: egg, grid: {spacing_px: 50, margin_px: 20, pattern: hex}}
design: {repetitions: 2, order: blocked_by_scene, practice_trials: 2, break_every: 60}
trial:
  probe: {blink_hz: 2.0, radius_px: 3}
  gauge: {radius_px: 30}
output: {dir: data}
