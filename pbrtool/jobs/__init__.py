"""The application layer (README "Layout"): one function per job, typed settings in and typed
results out, called by the command line, the scene baker and `pbrtool.api`."""
