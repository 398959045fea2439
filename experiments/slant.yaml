# The slant_2afc task: two flat, dotted patches one after the other; which was more slanted?
# (keys 1 or 2). Each scene is a standard; the comparison is its patch turned about its centre,
# keeping its tilt, by a slant difference that two interleaved QUEST+ procedures per standard
# choose trial by trial, with catch trials at the largest difference. `quadprobe analyze` fits
# each standard's psychometric function: the point of subjective equality, the JND, the lapse.
schema_version: 1
name: slant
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
  - id: slant30
    light: {ambient: 1.0, intensity: 0.0}  # no shading: slant from the texture alone
    surfaces:
      - type: general  # a plane through (0, 0, 2400), slanted 30 deg
        coefficients: {a11: 0, a22: 0, a33: 0, a12: 0, a13: 0, a23: 0, a14: 0,
                       a24: 0.25, a34: -0.433012701892, a44: 2078.46096908}
        clip: {x: [-170, 170], y: [-170, 170]}
        material: {albedo: 0.7}
        texture: {kind: random_dots, size_px: 24, dot_radius_px: 6, contrast: 0.8, seed: 5}
  - id: slant50
    light: {ambient: 1.0, intensity: 0.0}  # no shading: slant from the texture alone
    surfaces:
      - type: general  # a plane through (0, 0, 2400), slanted 50 deg
        coefficients: {a11: 0, a22: 0, a33: 0, a12: 0, a13: 0, a23: 0, a14: 0.383022221559,
                       a24: 0, a34: -0.321393804843, a44: 1542.69026325}
        clip: {x: [-170, 170], y: [-170, 170]}
        material: {albedo: 0.7}
        texture: {kind: random_dots, size_px: 24, dot_radius_px: 6, contrast: 0.8, seed: 5}
design:
  task: slant_2afc
  order: random
  practice_trials: 4
  break_every: 60
  slant_2afc: {min_deg: -12, max_deg: 12, step_deg: 1.5, procedures: 2, trials_per_procedure: 40,
               catch_trials: 4, interval_s: 0.8, gap_s: 0.4}
trial:
  blank_s: 0.5
output: {dir: data}
