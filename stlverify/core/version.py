"""The package's version, in one place (``pyproject.toml`` holds the same string)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
