# One occluding contour, four reliefs. An egg-shaped ellipsoid and three relatives with exactly
# its outline from the eye (contour_match: its relief along the lines of sight scaled by 0.5
# and 2, or sheared by 25 degrees), each over a floor and lit by a point light that casts
# shadows (the shadow on the floor is the one cue that tells the four apart in outline). Every
# scene is probed on the same hex grid over the ellipsoid; the grids fall on the same pixels
# because the outlines are the same. `quadprobe preview` shows the four side by side;
# `quadprobe simulate` and `analyze` reconstruct each perceived relief.
schema_version: 1
name: contours
seed: 20261217
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  refresh_hz: 60
  calibration: {eotf: sRGB}
  max_luminance_cd_m2: 100
  background_luminance: 0.05
scenes:
  - id: egg
    light: &lamp {position_px: [-700, 700, 1700], falloff_reference_px: 1300, cast_shadows: true,
                  ambient: 0.2, intensity: 0.8}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [230, 170, 140]
        rotate_deg: [[z, 30], [x, 20]]
        translate_px: [0, 0, 2400]
        material: {albedo: 0.8}
      - &floor
        type: general  # the plane y = -320 (2 a24 y + a44 = 0), a floor below the surfaces
        coefficients: {a11: 0, a22: 0, a33: 0, a12: 0, a13: 0, a23: 0, a14: 0, a24: 0.5, a34: 0,
                       a44: 320}
        clip: {x: [-900, 900], z: [1900, 3600]}
        material: {albedo: 0.6}
  - id: flatter
    light: *lamp
    surfaces:
      - {type: contour_match, of: egg.0, depth_scale: 0.5, material: {albedo: 0.8}}
      - *floor
  - id: deeper
    light: *lamp
    surfaces:
      - {type: contour_match, of: egg.0, depth_scale: 2.0, material: {albedo: 0.8}}
      - *floor
  - id: sheared
    light: *lamp
    surfaces:
      - {type: contour_match, of: egg.0, shear_deg: [25, 0], material: {albedo: 0.8}}
      - *floor
probes:
  # the same lattice in every scene, on the ellipsoid (surface 0), its shaded side included
  - {id: egg, scene: egg, grid: {spacing_px: 60, margin_px: 20, pattern: hex}, surface: 0,
     allow_shadow: true}
  - {id: flatter, scene: flatter, grid: {spacing_px: 60, margin_px: 20, pattern: hex}, surface: 0,
     allow_shadow: true}
  - {id: deeper, scene: deeper, grid: {spacing_px: 60, margin_px: 20, pattern: hex}, surface: 0,
     allow_shadow: true}
  - {id: sheared, scene: sheared, grid: {spacing_px: 60, margin_px: 20, pattern: hex}, surface: 0,
     allow_shadow: true}
design: {repetitions: 1, order: random, practice_trials: 2, break_every: 50}
trial:
  probe: {blink_hz: 2.0, radius_px: 3}
  gauge: {radius_px: 30}
output: {dir: data}
