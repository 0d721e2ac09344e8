"""Layer 4, files: tracks, vehicles, drivers, tyre sets, the shipped presets and lap reports.
No physics of its own; writes only new files, atomically (:mod:`diffveh.io.output`).
"""
