"""The model code that runs inside the FMUs.

This package is copied into every pythonfmu FMU's resources under a name unique to that FMU
(see flexlink.build), so it must import only numpy, the standard library and itself
(relative imports). It must never import the installed `flexlink` package.
"""
