# Probe grids end to end: an egg-shaped ellipsoid (shaded) and a saddle (checker texture and a
# highlight), each probed on a hex grid. `quadprobe demo` validates it, previews it, simulates a
# session and analyses it, reconstructing each perceived surface from the gauge settings.
schema_version: 1
name: grid
seed: 20261214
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
  - id: saddle
    light: {slant_deg: 40, tilt_deg: 100, ambient: 0.15, intensity: 0.85}
    antialias: 2
    surfaces:
      - type: hyperbolic_paraboloid
        semi_axes_px: [200, 200]
        depth_scale_px: 150
        rotate_deg: [[x, -60]]
        translate_px: [0, 0, 2400]
        clip: {u: [-260, 260], v: [-260, 260]}
        material: {albedo: 0.75, specular: 0.2, shininess: 30}
        texture: {kind: checker, size_px: 40, contrast: 0.3}
probes:
  # every lattice point on the visible surface at least 20 px from its edges: egg_0, egg_1, ...
  - {id: egg, scene: egg, grid: {spacing_px: 50, margin_px: 20, pattern: hex}}
  - {id: saddle, scene: saddle, grid: {spacing_px: 50, margin_px: 20, pattern: hex}}
design: {repetitions: 2, order: blocked_by_scene, practice_trials: 2, break_every: 60}
trial:
  probe: {blink_hz: 2.0, radius_px: 3}
  gauge: {radius_px: 30}
output: {dir: data}
