"""Tracking: finding people in depth (segmentation), and later body parts and skeletons."""
