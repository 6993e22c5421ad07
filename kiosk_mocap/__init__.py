"""kiosk-mocap: a Kinect v1 motion-capture recorder for headless Linux."""

__version__ = "0.1.0"
