# The shape_index task: at each probe the observer says which of five shapes the surface has
# there (keys 1 cup, 2 rut, 3 saddle, 4 ridge, 5 cap). One scene for each shape: a bowl and a
# trough seen from inside (their near halves clipped away), a saddle, a cylinder and an egg,
# each probed on a hex grid. The engine records the exact principal curvatures, shape index and
# category at every probe; `quadprobe analyze` gives the confusion matrix.
schema_version: 1
name: shapes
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
  - id: bowl
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.15, intensity: 0.85}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [240, 180, 160]
        translate_px: [0, 0, 2400]
        clip: {w: [0, 160]}  # the far half: its inside faces the eye
        material: {albedo: 0.8}
  - id: trough
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.15, intensity: 0.85}
    surfaces:
      - type: elliptic_cylinder
        semi_axes_px: [200, 200]
        rotate_deg: [[x, 90]]  # the axis vertical; local v along the line of sight
        translate_px: [0, 0, 2400]
        clip: {v: [0, 200], w: [-220, 220]}
        material: {albedo: 0.8}
  - id: saddle
    light: {slant_deg: 40, tilt_deg: 100, ambient: 0.15, intensity: 0.85}
    surfaces:
      - type: hyperbolic_paraboloid
        semi_axes_px: [200, 200]
        depth_scale_px: 150
        rotate_deg: [[x, -60]]
        translate_px: [0, 0, 2400]
        clip: {u: [-260, 260], v: [-260, 260]}
        material: {albedo: 0.75}
  - id: column
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.15, intensity: 0.85}
    surfaces:
      - type: elliptic_cylinder
        semi_axes_px: [200, 200]
        rotate_deg: [[x, 90]]
        translate_px: [0, 0, 2400]
        clip: {v: [-200, 0], w: [-220, 220]}
        material: {albedo: 0.8}
  - id: egg
    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, intensity: 0.9}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [240, 180, 150]
        rotate_deg: [[z, 30], [x, 10]]
        translate_px: [0, 0, 2400]
        material: {albedo: 0.8}
probes:
  - {id: bowl, scene: bowl, grid: {spacing_px: 70, margin_px: 25, pattern: hex}}
  - {id: trough, scene: trough, grid: {spacing_px: 70, margin_px: 25, pattern: hex}}
  - {id: saddle, scene: saddle, grid: {spacing_px: 70, margin_px: 25, pattern: hex}}
  - {id: column, scene: column, grid: {spacing_px: 70, margin_px: 25, pattern: hex}}
  - {id: egg, scene: egg, grid: {spacing_px: 70, margin_px: 25, pattern: hex}}
design: {task: shape_index, repetitions: 1, order: random, practice_trials: 3, break_every: 60}
trial:
  blank_s: 0.3
  probe: {blink_hz: 2.0, radius_px: 3, duration_s: 1.0}
output: {dir: data}
