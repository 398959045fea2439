"""Display calibration (`quadprobe calibrate`): patches measured with a meter, models fitted and
chosen by cross-validation, the tables `display.calibration` reads, and a validation through
them.

`plan` orders the measurements, `log` keeps every reading on disk as it arrives (a killed
calibration resumes), `fit` holds the models, `run` drives a meter and a patch display through
a plan and writes the results.
"""
