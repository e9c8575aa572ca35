"""Named tolerances: each says where its size comes from, so a test's margin is a claim that can fail."""

# float64 arithmetic that should agree to rounding (closed forms, the same sum in another order)
EXACT = 1e-12
# a value that went through float32 storage (an EXR or a float32 kernel): 24-bit mantissa
FLOAT32 = 2e-6
# half floats (OpenEXR HALF, the DFG --half table): 11-bit mantissa, 2^-11 relative
HALF = 1e-3
# a quadrature's own error where it is converged (Gauss-Legendre over smooth integrands)
QUADRATURE = 1e-6
# the prefilter's accuracy goals (issue 11, README "Accuracy and speed"): median and p90 relative error
PREFILTER_MEDIAN = {"draft": 2e-2, "default": 5e-3, "high": 1e-3}
PREFILTER_P90 = {"draft": 5e-2, "default": 2e-2, "high": 5e-3}
