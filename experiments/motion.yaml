# Structure from motion. Three random-dot half-ellipsoids lit evenly (so that only their motion
# shows their shape) rock about the vertical axis through their centre, 5 degrees a sweep (from
# -2.5 to +2.5) in 400 ms a sweep, drawn as apparent motion with 2, 4 or 8 frames a sweep
# (frames_per_cycle 4, 8, 16: a cycle is two sweeps), after a VSS 2012 study of kinetic depth;
# the 8-frame condition again in orthographic projection (parallel rays: no perspective cue to
# depth, only the motion; the classic kinetic-depth display); and a shaded saddle turning about the line of sight once every 6 s. Every frame is rendered
# at its own pose; the probe moves with the surface and the gauge turns with it; settings and
# truth refer to the reference pose (angle 0, the surfaces as given here).
# `quadprobe render experiments/motion.yaml --scene rock8 --time-s 0.2 --png pose.png` draws a
# pose; `quadprobe preview` writes each moving scene's poses as a strip and an animation.
schema_version: 1
name: motion
seed: 20261216
display:
  resolution_px: [1920, 1080]
  size_cm: [52.7, 29.6]
  viewing_distance_cm: 57.0
  refresh_hz: 60
  calibration: {eotf: sRGB}
  max_luminance_cd_m2: 100
  background_luminance: 0.05
scenes:
  - id: rock2
    light: {ambient: 1.0, intensity: 0.0}
    surfaces:
      - &half_ellipsoid
        type: ellipsoid
        semi_axes_px: [200, 150, 120]
        translate_px: [0, 0, 2300]
        clip: {w: [-120, 0]}
        material: {albedo: 0.8}
        texture: {kind: random_dots, size_px: 10, dot_radius_px: 3, contrast: 0.9, seed: 3}
        motion: {axis: y, waveform: triangle, amplitude_deg: 2.5, period_s: 0.8, phase_deg: 90,
                 frames_per_cycle: 4}
  - id: rock4
    light: {ambient: 1.0, intensity: 0.0}
    surfaces:
      - <<: *half_ellipsoid
        motion: {axis: y, waveform: triangle, amplitude_deg: 2.5, period_s: 0.8, phase_deg: 90,
                 frames_per_cycle: 8}
  - id: rock8
    light: {ambient: 1.0, intensity: 0.0}
    surfaces:
      - <<: *half_ellipsoid
        motion: {axis: y, waveform: triangle, amplitude_deg: 2.5, period_s: 0.8, phase_deg: 90,
                 frames_per_cycle: 16}
  - id: rock8_ortho
    projection: orthographic
    light: {ambient: 1.0, intensity: 0.0}
    surfaces:
      - <<: *half_ellipsoid
        motion: {axis: y, waveform: triangle, amplitude_deg: 2.5, period_s: 0.8, phase_deg: 90,
                 frames_per_cycle: 16}
  - id: saddle
    light: {slant_deg: 40, tilt_deg: 100, ambient: 0.15, intensity: 0.85}
    surfaces:
      - type: hyperbolic_paraboloid
        semi_axes_px: [180, 180]
        depth_scale_px: 140
        rotate_deg: [[x, -40]]
        translate_px: [0, 0, 2300]
        clip: {u: [-220, 220], v: [-220, 220]}
        material: {albedo: 0.75}
        motion: {axis: z, waveform: constant, period_s: 6.0}
probes:
  - {id: rock2, scene: rock2, grid: {spacing_px: 90, margin_px: 25, pattern: hex}}
  - {id: rock4, scene: rock4, grid: {spacing_px: 90, margin_px: 25, pattern: hex}}
  - {id: rock8, scene: rock8, grid: {spacing_px: 90, margin_px: 25, pattern: hex}}
  - {id: rock8_ortho, scene: rock8_ortho, grid: {spacing_px: 90, margin_px: 25, pattern: hex}}
  - {id: saddle, scene: saddle, grid: {spacing_px: 90, margin_px: 25, pattern: hex}}
design: {repetitions: 1, order: blocked_by_scene, practice_trials: 2, break_every: 40}
trial:
  blank_s: 0.3
  probe: {blink_hz: 2.5, radius_px: 3, duration_s: 1.6}
  gauge: {radius_px: 30}
output: {dir: data}
