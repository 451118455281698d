"""Perception from images: object pose (AprilTag, external estimators)."""
