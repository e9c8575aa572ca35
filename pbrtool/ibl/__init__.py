"""Image-based lighting bakes: DFG table, environment prefiltering."""
