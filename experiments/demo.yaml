# The bundled demo: a shaded egg-shaped ellipsoid and a saddle (hyperbolic paraboloid), probed
# by pixel and by orientation. `quadprobe validate experiments/demo.yaml` resolves every probe.
schema_version: 1
name: demo
seed: 20261213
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
    antialias: 1
    surfaces:
      - type: ellipsoid
        semi_axes_px: [240, 180, 150]
        rotate_deg: [[z, 30], [x, 10]]
        translate_px: [0, 0, 2400]
        material: {albedo: 0.8, specular: 0.0, shininess: 20}
        texture: {kind: none}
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
  - {id: centre, scene: egg, pixel: [960, 540]}
  - {id: upper_left, scene: egg, pixel: [880, 460]}
  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}
  - {id: B, scene: egg, normal: {slant_deg: 50, tilt_deg: 200}}
  - {id: saddle_centre, scene: saddle, pixel: [960, 540]}
  - {id: saddle_C, scene: saddle, normal: {slant_deg: 60, tilt_deg: 80}}
design: {repetitions: 2, order: random, practice_trials: 2, break_every: 40}
trial:
  probe: {blink_hz: 2.0, radius_px: 3}
  gauge: {radius_px: 30}
output: {dir: data}
