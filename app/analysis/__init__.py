"""Analysis of gauge settings: per-trial errors, summaries, plots, and surface reconstruction.

Errors per trial (view convention: slant from the line of sight, tilt in the picture plane):

* the angular error between the set and the true normal (degrees, atan2 form);
* the signed slant error, set minus true;
* the tilt error, set minus true, wrapped into (-180, 180]; undefined where either slant is 0.

Summaries (practice trials excluded) per probe, per scene, per participant and per participant
and scene: means and SDs (circular mean and circular SD, sqrt(-2 ln R), for tilt), and the
correlation and regression slope of set against true slant.

Reconstruction (Koenderink, van Doorn and Kappers 1992) for each participant and scene: the
probe positions are triangulated (Delaunay, keeping triangles whose centre shows the surface and
whose edges are not much longer than the grid's spacing), each edge gets the depth increment the
settings imply, and the depths follow by least squares with their mean fixed at 0. Depth is
integrated as log distance along the line of sight, which is exact under perspective: on the
ray p = t (X, Y, z_p) through screen point (X, Y) a surface with unit normal n has
d ln t / dX = -n_x / (n . d) and d ln t / dY = -n_y / (n . d). Depths are reported as relief in
pixels at the scene's true mean distance, zbar (ln t - mean ln t), for the settings and for the
true points alike, so both share one unit. The edge residuals of the fit, per triangle, are the
consistency map: how far the settings are from being the gradients of any surface.

Modules: `trials` (reading and checking the CSVs), `summaries` (errors and summaries),
`reconstruction`, `sources` (the experiment behind a CSV), `plots`, `report` (`analyze`).
"""

from quadprobe.analysis.reconstruction import (
    RECON_COLUMNS,
    integrate_depth,
    log_depth_gradient,
    reconstruct,
    triangulate,
)
from quadprobe.analysis.report import AnalysisResult, analyze
from quadprobe.analysis.summaries import (
    circular_mean_deg,
    circular_sd_deg,
    summarise,
    trial_errors,
    wrap180,
)
from quadprobe.analysis.trials import REQUIRED, AnalysisError, load_trials

__all__ = [
    "RECON_COLUMNS",
    "REQUIRED",
    "AnalysisError",
    "AnalysisResult",
    "analyze",
    "circular_mean_deg",
    "circular_sd_deg",
    "integrate_depth",
    "load_trials",
    "log_depth_gradient",
    "reconstruct",
    "summarise",
    "trial_errors",
    "triangulate",
    "wrap180",
]
