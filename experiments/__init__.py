"""The bundled example experiments: package data `quadprobe.experiments` (`quadprobe examples`)."""
