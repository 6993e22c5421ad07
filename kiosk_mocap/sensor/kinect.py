"""The Kinect v1 driver: find the sensor's USB devices, open them, read calibration, stream
depth, drive tilt / LED / accelerometer. Speaks only to the `Transport` interface."""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass

from . import protocol as P
from .camera import CameraCommandError, CameraCommands
from .depth import (FALLBACK_CALIBRATION, DepthCalibration, DepthIntrinsics,
                    intrinsics_from_calibration, raw_to_mm_table)
from .motor import AudioBulkMotor, MotorControl, MotorDevice, MotorUnavailable, clamp_tilt, \
    led_code
from .state import TiltState
from .stream import DepthStream
from .transport import DeviceGone, DeviceHandle, Transport, UsbBusy, UsbDeviceInfo, UsbError
from ..errors import KioskError

AUDIO_FIRMWARE_MISSING = (
    "tilt and the accelerometer on this model go through the audio device, which needs "
    "Microsoft's audio firmware (audios.bin) uploaded first; kiosk-mocap does not ship it. "
    "Depth streaming works without it")


class NoKinect(KioskError):
    pass


@dataclass
class KinectUnit:
    """The USB devices that make up one sensor."""
    camera: UsbDeviceInfo
    motor: UsbDeviceInfo | None
    audio: UsbDeviceInfo | None

    @property
    def model(self) -> str:
        return P.camera_model(self.camera.product_id, self.camera.bcd_device)

    @property
    def audio_firmware(self) -> bool | None:
        """True when the audio device runs uploaded firmware (2+ interfaces); None if absent."""
        if self.audio is None:
            return None
        return self.audio.num_interfaces >= P.AUDIO_FIRMWARE_INTERFACES


def _sibling(camera: UsbDeviceInfo, candidates: list[UsbDeviceInfo]) -> UsbDeviceInfo | None:
    """libfreenect's rule: same parent hub, else the only one on the bus, else the only one."""
    same_hub = [d for d in candidates if d.parent_key == camera.parent_key and d.port_numbers]
    if len(same_hub) == 1:
        return same_hub[0]
    same_bus = [d for d in candidates if d.bus == camera.bus]
    if len(same_bus) == 1:
        return same_bus[0]
    return candidates[0] if len(candidates) == 1 else None


def find_kinects(transport: Transport) -> list[KinectUnit]:
    devices = transport.list_devices(P.VENDOR_MICROSOFT)
    cameras = [d for d in devices if d.product_id in P.CAMERA_PIDS]
    motors = [d for d in devices if d.product_id == P.PID_MOTOR]
    audios = [d for d in devices if d.product_id in P.AUDIO_PIDS]
    units = []
    for cam in sorted(cameras, key=lambda d: (d.bus, d.port_numbers, d.address)):
        model = P.camera_model(cam.product_id, cam.bcd_device)
        motor = _sibling(cam, motors) if model == P.MODEL_1414 else None
        units.append(KinectUnit(cam, motor, _sibling(cam, audios)))
    return units


class Kinect:
    """An opened sensor. Use `Kinect.open(transport)`; close() (or `with`) always cleans up,
    even after an unplug."""

    def __init__(self, transport: Transport, unit: KinectUnit, *, command_timeout_ms: int = 500,
                 command_retries: int = 2):
        self.transport = transport
        self.unit = unit
        self.model = unit.model
        self.warnings: list[str] = []
        self.camera: DeviceHandle | None = None
        self._motor_handle: DeviceHandle | None = None
        self._detached_kernel_driver = False
        self._streams: list[DepthStream] = []
        self._motor: MotorControl | None = None
        self._motor_problem: str | None = None
        self.serial: str | None = None
        self.calibration: DepthCalibration = FALLBACK_CALIBRATION
        self._lock = threading.Lock()
        try:
            self._open(command_timeout_ms, command_retries)
        except BaseException:
            self.close()
            raise

    @classmethod
    def open(cls, transport: Transport, serial: str | None = None, index: int = 0,
             **kwargs) -> "Kinect":
        units = find_kinects(transport)
        if not units:
            raise NoKinect("no Kinect v1 camera was found on USB",
                           hint="plug it in (it needs its own power supply), check `lsusb` for "
                                "045e:02ae, then run `kiosk-mocap devices`")
        if serial is None:
            if index >= len(units):
                raise NoKinect(f"there is no Kinect number {index}: {len(units)} found")
            return cls(transport, units[index], **kwargs)
        for unit in units:
            k = cls(transport, unit, **kwargs)
            if k.serial == serial:
                return k
            k.close()
        raise NoKinect(f"no Kinect with serial {serial} is plugged in",
                       hint="run `kiosk-mocap devices` to see the serials present")

    # -- opening ---------------------------------------------------------------------------
    def _open(self, timeout_ms: int, retries: int) -> None:
        unit = self.unit
        audio_serial = None
        if self.model != P.MODEL_1414 and unit.audio is not None:
            audio_serial = self._open_audio()
        cam = self.camera = self.transport.open(unit.camera)
        if cam.kernel_driver_active(0):
            try:
                cam.detach_kernel_driver(0)
            except UsbError as exc:
                raise UsbBusy("the gspca_kinect kernel driver holds the Kinect camera and "
                              f"could not be detached ({exc.message})",
                              hint="run `sudo modprobe -r gspca_kinect`, and install "
                                   "systemd/blacklist-gspca-kinect.conf so it stays away"
                              ) from exc
            self._detached_kernel_driver = True
        cam.claim_interface(0)
        if self.model == P.MODEL_K4W:
            try:
                cam.set_alt_setting(0, 1)
            except UsbError as exc:
                raise UsbError("the Kinect for Windows camera refused alternate setting 1, "
                               f"which it needs to stream ({exc.message})",
                               hint="unplug and replug the sensor and its power supply"
                               ) from exc
        serial = cam.serial_number()
        if not serial or serial == P.ZERO_SERIAL:
            serial = audio_serial or serial      # 1473 / K4W cameras all say 0000000000000000
        self.serial = serial
        if unit.motor is not None:
            self._motor_handle = self.transport.open(unit.motor)
            self._motor_handle.claim_interface(0)
            self._motor = MotorDevice(self._motor_handle)
        elif self._motor is None and self._motor_problem is None:
            self._motor_problem = "no motor or audio device was found next to the camera"
        self.commands = CameraCommands(cam, timeout_ms=timeout_ms, retries=retries)
        try:
            self.calibration = self.commands.read_calibration(self.model)
        except CameraCommandError as exc:
            self.calibration = FALLBACK_CALIBRATION
            self.warnings.append(f"could not read the depth calibration ({exc.message}); "
                                 "using libfreenect's default constants")
        self.mm_table = raw_to_mm_table(self.calibration)

    def _open_audio(self) -> str | None:
        """1473 / K4W: the audio device carries the serial, the keep-alive LED and (with
        firmware) the motor. libfreenect also resets it first; that reset made one user's
        1473 fail (#543), so it is left out."""
        unit = self.unit
        handle = self.transport.open(unit.audio)
        keep = False
        try:
            serial = handle.serial_number()
            handle.claim_interface(0)
            motor = AudioBulkMotor(handle)
            try:
                # Newer 1473s re-enumerate soon after opening unless the LED is set (PR #361).
                motor.set_led(P.LED_COLOURS["green"][1])
            except (UsbError, KioskError) as exc:
                if isinstance(exc, DeviceGone):
                    raise
                self.warnings.append(f"the keep-alive LED command got no answer ({exc})")
            if unit.audio_firmware:
                self._motor = motor
                self._motor_handle = handle
                keep = True
            else:
                self._motor_problem = AUDIO_FIRMWARE_MISSING
            return serial
        finally:
            if not keep:
                with contextlib.suppress(UsbError):
                    handle.release_interface(0)
                handle.close()

    # -- depth -----------------------------------------------------------------------------
    @property
    def intrinsics(self) -> DepthIntrinsics:
        return intrinsics_from_calibration(self.calibration)

    def start_depth(self, *, when_full: str = "drop", max_queue: int = 4,
                    transfers: int = P.ISO_TRANSFERS,
                    packets_per_transfer: int = P.ISO_PACKETS_PER_TRANSFER) -> DepthStream:
        cam = self._camera()
        stream = DepthStream(self.mm_table, max_queue=max_queue, when_full=when_full)
        size = cam.max_iso_packet_size(P.EP_DEPTH)
        if size <= 0:
            size = P.ISO_PACKET_SIZE_FALLBACK
        # libfreenect queues the transfers before the register writes, so the first packets
        # of the first frame have somewhere to go.
        iso = cam.start_iso(P.EP_DEPTH, size, transfers, packets_per_transfer,
                            stream.on_packets, stream.on_error)
        stream.iso = iso
        try:
            for reg, value in P.DEPTH_START_SEQUENCE:
                self.commands.write_register(reg, value)
        except BaseException:
            iso.stop()
            raise
        stream.on_stop = lambda: self._stop_depth(iso)
        with self._lock:
            self._streams.append(stream)
        return stream

    def _stop_depth(self, iso) -> None:
        # the stream register goes first, then the transfers, as libfreenect does
        with contextlib.suppress(UsbError, KioskError):
            self.commands.write_register(P.REG_DEPTH_CONTROL, P.DEPTH_STOP)
        iso.stop()

    def _camera(self) -> DeviceHandle:
        if self.camera is None:
            raise KioskError("the Kinect is closed")
        return self.camera

    # -- motor -----------------------------------------------------------------------------
    @property
    def motor_available(self) -> bool:
        return self._motor is not None

    @property
    def motor_problem(self) -> str | None:
        return None if self._motor is not None else self._motor_problem

    def _need_motor(self) -> MotorControl:
        if self._motor is None:
            raise MotorUnavailable(f"this Kinect ({P.MODEL_NAMES[self.model]}) cannot do that "
                                   f"here: {self._motor_problem}",
                                   hint="depth streaming is unaffected")
        return self._motor

    def set_tilt(self, degrees: float) -> float:
        """Clamped to the motor's +-31 degrees; returns the angle actually asked for."""
        angle = clamp_tilt(degrees)
        self._need_motor().set_tilt(angle)
        return angle

    def set_led(self, colour: str) -> int:
        code = led_code(colour, self.model)
        self._need_motor().set_led(code)
        return code

    def tilt_state(self) -> TiltState:
        return self._need_motor().state()

    def gravity(self) -> tuple[float, float, float]:
        return self.tilt_state().gravity

    # -- closing ---------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            streams, self._streams = self._streams, []
        for s in streams:
            with contextlib.suppress(Exception):
                s.stop()
        cam, self.camera = self.camera, None
        if cam is not None:
            with contextlib.suppress(UsbError):
                cam.release_interface(0)
            if self._detached_kernel_driver:
                with contextlib.suppress(UsbError):
                    cam.attach_kernel_driver(0)
            with contextlib.suppress(UsbError):
                cam.close()
        mh, self._motor_handle = self._motor_handle, None
        if mh is not None:
            with contextlib.suppress(UsbError):
                mh.release_interface(0)
            with contextlib.suppress(UsbError):
                mh.close()

    def __enter__(self) -> "Kinect":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wait_for_kinect(transport: Transport, serial: str | None, timeout_s: float,
                    poll_s: float = 0.1, **kwargs) -> Kinect:
    """Reopen a sensor after an unplug: poll the bus until it (same serial) is back."""
    deadline = time.monotonic() + timeout_s
    last: Exception | None = None
    while True:
        try:
            return Kinect.open(transport, serial=serial, **kwargs)
        except (NoKinect, DeviceGone) as exc:
            last = exc
        if time.monotonic() >= deadline:
            raise NoKinect(f"the Kinect{' ' + serial if serial else ''} did not come back "
                           f"within {timeout_s:g} s",
                           hint="check its USB cable and power supply") from last
        time.sleep(poll_s)
