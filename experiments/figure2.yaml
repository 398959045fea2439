# Mingolla & Todd's Figure 2: a sphere and an ellipsoid, each probed at the same lettered
# orientations, so that points with the same letter have the same local surface orientation.
# The ellipsoid is the paper's example: a11, a22, a33 = (1/80)^2, (1/60)^2, (1/50)^2, 160 px
# long and 100 px wide, here enlarged 2.5 times for a 1920 x 1080 display.
schema_version: 1
name: figure2
seed: 1984
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  calibration: {eotf: sRGB}
scenes:
  - id: sphere
    light: {slant_deg: 20, tilt_deg: 120}
    surfaces:
      - type: sphere
        radius_px: 170
        translate_px: [0, 0, 2400]
  - id: ellipsoid
    light: {slant_deg: 20, tilt_deg: 120}
    surfaces:
      - type: ellipsoid
        semi_axes_px: [200, 150, 125]
        rotate_deg: [[z, -25]]
        translate_px: [0, 0, 2400]
probes:
  - {id: sphere_A, scene: sphere, normal: {slant_deg: 0, tilt_deg: 0}}
  - {id: sphere_B, scene: sphere, normal: {slant_deg: 30, tilt_deg: 0}}
  - {id: sphere_C, scene: sphere, normal: {slant_deg: 30, tilt_deg: 90}}
  - {id: sphere_D, scene: sphere, normal: {slant_deg: 45, tilt_deg: 180}}
  - {id: sphere_E, scene: sphere, normal: {slant_deg: 60, tilt_deg: 270}}
  - {id: sphere_F, scene: sphere, normal: {slant_deg: 60, tilt_deg: 45}}
  - {id: ellipsoid_A, scene: ellipsoid, normal: {slant_deg: 0, tilt_deg: 0}}
  - {id: ellipsoid_B, scene: ellipsoid, normal: {slant_deg: 30, tilt_deg: 0}}
  - {id: ellipsoid_C, scene: ellipsoid, normal: {slant_deg: 30, tilt_deg: 90}}
  - {id: ellipsoid_D, scene: ellipsoid, normal: {slant_deg: 45, tilt_deg: 180}}
  - {id: ellipsoid_E, scene: ellipsoid, normal: {slant_deg: 60, tilt_deg: 270}}
  - {id: ellipsoid_F, scene: ellipsoid, normal: {slant_deg: 60, tilt_deg: 45}}
design: {repetitions: 3, order: blocked_by_scene}
