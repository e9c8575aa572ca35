"""Named tolerances: each says where its size comes from, so a test's margin is a claim that can fail."""

# float64 arithmetic that should agree to rounding (closed forms, the same sum in another order)
EXACT = 1e-12
# a value that went through float32 storage (an EXR or a float32 kernel): 24-bit mantissa
FLOAT32 = 2e-6
# the prefilter's accuracy goals (docs/accuracy.md): median and 90th-percentile
# relative error of every prefiltered level against brute force
PREFILTER_GOALS = {"default": (5e-3, 2e-2), "high": (1e-3, 5e-3)}
