"""File formats: Kinect XML takes, BVH, importers for other skeleton data."""
