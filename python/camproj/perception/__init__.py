"""Perception: saliency with depth -> regions -> clouds -> object frames (seed Sec. 3.3, 3.4)."""
