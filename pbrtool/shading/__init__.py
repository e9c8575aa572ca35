"""NumPy-only shading kernels: BRDF terms, sampling. Imports nothing but NumPy."""
