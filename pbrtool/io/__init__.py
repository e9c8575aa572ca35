"""The only package that touches files and OpenImageIO."""
