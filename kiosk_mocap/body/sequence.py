"""Rendering a performance frame by frame: performers in a room, seen by a noisy Kinect.

`Sequence` ties the pieces together: a camera, a room (cast once), performers (a motion,
a body and a placement each), the noise model and its random generator. `frame(k)` gives
what the sensor would have sent at output frame k (raw disparity and millimetres) with its
ground truth: the player and body-part images (only where there is a reading, as the SDK's
player index) and every performer's 20 joints in the camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sensor.depth import DepthCalibration
from ..skeleton import JOINT_COUNT
from .camera import Camera
from .model import build_body
from .motion import FRAME_RATE, Performer
from .noise import DisparityModel, KinectNoise, sense
from .scene import Background, Render, Room, render_background, render_people


@dataclass
class Frame:
    index: int
    time_s: float
    raw: np.ndarray          # (H, W) uint16 disparity, 2047 = no reading
    mm: np.ndarray           # (H, W) uint16, 0 = no reading
    person: np.ndarray       # (H, W) uint8, 0 = no one, k = performer k (1-based), read pixels
    part: np.ndarray         # (H, W) uint8 body part, read pixels only
    joints: np.ndarray       # (P, 20, 3) camera frame; nan rows for performers not on stage
    ideal: Render            # the noise-free render


class Sequence:
    def __init__(self, camera: Camera, room: Room, performers: list[Performer],
                 noise: KinectNoise | None = KinectNoise(), seed: int = 0,
                 calibration: DepthCalibration | None = None, frame_count: int | None = None):
        self.camera = camera
        self.room = room
        self.performers = list(performers)
        self.noise = noise
        self.model = DisparityModel(calibration)
        self.calibration = self.model.calibration
        self.rng = np.random.default_rng(seed)
        self.background: Background = render_background(camera, room)
        if frame_count is None:
            frame_count = self.performers[0].frame_count if self.performers else 0
        self.frame_count = frame_count

    def joints(self, k: int) -> np.ndarray:
        out = np.full((len(self.performers), JOINT_COUNT, 3), np.nan)
        for i, p in enumerate(self.performers):
            pose = p.pose(k)
            if pose is not None:
                out[i] = self.camera.world_to_camera(pose)
        return out

    def ideal(self, k: int) -> tuple[Render, np.ndarray]:
        joints = self.joints(k)
        bodies = [build_body(joints[i], p.shape, person=i)
                  for i, p in enumerate(self.performers) if np.isfinite(joints[i]).all()]
        return render_people(self.background, bodies), joints

    def frame(self, k: int) -> Frame:
        r, joints = self.ideal(k)
        seen = sense(r.depth, r.cos, self.camera, self.model, self.noise, self.rng)
        valid = seen.mm > 0
        person = np.where(valid, r.person, 0).astype(np.uint8)
        part = np.where(valid, r.part, 0).astype(np.uint8)
        return Frame(k, k / FRAME_RATE, seen.raw, seen.mm, person, part, joints, r)

    def __iter__(self):
        for k in range(self.frame_count):
            yield self.frame(k)
