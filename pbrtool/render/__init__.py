"""Preview rendering: camera and sphere geometry, split-sum and Monte Carlo integrators, tone mapping."""
