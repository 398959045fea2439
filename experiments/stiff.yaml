# The stiff cases of DESIGN section 4 as scenes. The display is seen from 10 m (z_p = 40000 px
# exactly) so that a surface 1e4 radii away still covers pixels; the optical axis sits on a
# pixel centre, so the ray through pixel (1585, 539) runs exactly along an asymptote of the
# hyperboloid in scene `asymptote` (a = 0 in Eq. 6).
schema_version: 1
name: stiff
seed: 7
display:
  resolution_px: [1920, 1080]
  size_cm: [48.0, 27.0]
  viewing_distance_cm: 1000.0
  eye_offset_px: [0.5, 0.5]
scenes:
  - id: far_sphere
    surfaces: [{type: sphere, radius_px: 40, translate_px: [0, 0, 400000]}]
  - id: pancake
    surfaces: [{type: ellipsoid, semi_axes_px: [400, 400, 0.4], rotate_deg: [[x, 60]], translate_px: [0, 0, 40000]}]
  - id: needle
    surfaces: [{type: ellipsoid, semi_axes_px: [0.4, 0.4, 400], rotate_deg: [[y, 80], [x, 10]], translate_px: [0, 0, 40000]}]
  - id: eye_near_huge_sphere
    surfaces: [{type: sphere, radius_px: 1000000, translate_px: [0, 0, 1000010]}]
  - id: asymptote
    surfaces: [{type: hyperboloid_one_sheet, semi_axes_px: [512, 512, 32768], translate_px: [0, 0, 80000]}]
  - id: cylinder_axial
    surfaces: [{type: elliptic_cylinder, semi_axes_px: [300, 300], translate_px: [0, 0, 0], clip: {w: [1000, 100000000]}}]
  - id: eye_inside
    surfaces: [{type: ellipsoid, semi_axes_px: [500, 400, 300], translate_px: [10, 20, 100]}]
  - id: huge_translation
    surfaces: [{type: sphere, radius_px: 2000, translate_px: [200000, 100000, 10000000]}]
  - id: wide_coefficients
    surfaces:
      - type: general
        coefficients: {a11: 1.0e-6, a22: 4.0e-6, a33: 1.0e-4, a12: 0, a13: 0, a23: 0,
                       a14: 0, a24: 0, a34: -10.0, a44: 999999.0}
  - id: cone_apex
    surfaces: [{type: elliptic_cone, semi_axes_px: [100, 100, 300], rotate_deg: [[x, 30]], translate_px: [0, 0, 40000], clip: {w: [-500, 500]}}]
probes:
  - {id: far_front, scene: far_sphere, normal: {slant_deg: 0, tilt_deg: 0}}
  - {id: pancake_centre, scene: pancake, pixel: [960, 540]}
  - {id: huge_slant_0, scene: eye_near_huge_sphere, normal: {slant_deg: 0, tilt_deg: 0}}
  - {id: asymptotic_ray, scene: asymptote, pixel: [1585, 539]}
  - {id: axial, scene: cylinder_axial, pixel: [961, 540]}
  - {id: inside, scene: eye_inside, normal: {slant_deg: 2, tilt_deg: 70}}
  - {id: far_off_axis, scene: huge_translation, normal: {slant_deg: 10, tilt_deg: 200}}
  - {id: cone_side, scene: cone_apex, pixel: [1000, 700]}
