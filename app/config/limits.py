"""The schema's bounds: far beyond any study, they keep every computation finite.

`quadprobe.config.models` and the checks in `quadprobe.config.build` use them; they live apart so
that reading them imports no schema library.
"""

# Every number is strict (`true` is not 1) and finite (no .nan or .inf). The bounds are far
# beyond any study and keep every computation finite: a length of 1e9 px is 300 km on a lab
# display, and 1e-3 px is a thousandth of a pixel.

#: Lengths of surfaces (radius, semi-axes, depth scale), px.
LENGTH_PX = (1e-3, 1e9)
#: Positions (translations, clip slabs, probe hints), px either side of the eye.
POSITION_PX = 1e9
#: Angles (rotations, tilts), degrees either way: ten turns.
ANGLE_DEG = 3600.0
#: The display: pixels per side, and pixels in all (a little over 8K UHD, 7680 x 4320).
MAX_SIDE_PX = 16384
MAX_DISPLAY_PX = 40_000_000
#: Counts: scenes, surfaces per scene (the shader holds each surface's uniforms), probes
#: (after grids expand), trials per session, and the stimulus time a session needs at least.
MAX_SCENES = 256
MAX_SURFACES = 16
MAX_PROBES = 10_000
MAX_TRIALS = 100_000
MAX_SESSION_S = 24 * 3600.0
#: Durations of a trial's phases, seconds.
MAX_PHASE_S = 60.0
