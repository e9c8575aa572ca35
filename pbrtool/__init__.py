"""pbrtool: offline material authoring for Filament's physically based rendering model."""

__version__ = "0.1.0"
__all__ = ["__version__"]
