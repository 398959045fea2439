"""The display LUTs that ship with quadprobe: colour-science's sRGB and BT.1886 tables.

Written by `tools/generate_luts.py` (`quadprobe.stimuli.colour.write_packaged_luts`); see
`manifest.json` for the colour-science version, the sampling and each file's sha256.
"""
