"""Motion maths on numpy arrays: rotations, bone lengths, spaces, resampling."""
