# The shape_setting task: at each probe the observer sets the shape index of the surface there
# on a scale from cup (-1) through rut, saddle and ridge to cap (1): Left and Right move the
# marker (Shift: finer), a drag of the mouse moves it, Space or Enter confirms. The scenes are
# shapes.yaml's: a bowl and a trough seen from inside, a saddle, a cylinder and an egg, each
# probed on a hex grid. Each row holds the engine's exact shape index and curvedness at the
# probe beside the setting; `quadprobe analyze` gives the error and the correlations.
schema_version: 1
name: shape_setting
seed: 20261220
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
  - {id: bowl, scene: bowl, grid: {spacing_px: 100, margin_px: 25, pattern: hex}}
  - {id: trough, scene: trough, grid: {spacing_px: 100, margin_px: 25, pattern: hex}}
  - {id: saddle, scene: saddle, grid: {spacing_px: 100, margin_px: 25, pattern: hex}}
  - {id: column, scene: column, grid: {spacing_px: 100, margin_px: 25, pattern: hex}}
  - {id: egg, scene: egg, grid: {spacing_px: 100, margin_px: 25, pattern: hex}}
design: {task: shape_setting, repetitions: 1, order: random, practice_trials: 3, break_every: 40}
trial:
  blank_s: 0.3
  probe: {blink_hz: 2.0, radius_px: 3, duration_s: 1.0}
output: {dir: data}
