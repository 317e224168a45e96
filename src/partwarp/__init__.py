"""partwarp: one-shot, cross-geometry skill transfer by part decomposition."""

__version__ = "0.1.0"
