"""The one seam where hardware is replaced: what the Kinect driver needs from USB.

Two implementations: `libusb.LibusbTransport` (real devices) and `virtual.VirtualTransport`
(the virtual Kinect). The driver sees only this interface, so the code above it is the code
that runs on a real sensor.

Unplug notification: an isochronous stream whose device disappears ends with `on_error`
called once with `DeviceGone`; every other call on a vanished device raises `DeviceGone`.
Replug is seen by calling `list_devices()` again (a replugged Kinect has a new address).
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from ..errors import KioskError


class UsbError(KioskError):
    """A USB operation failed; the message says which and what to do."""


class UsbUnavailable(UsbError):
    """libusb could not be loaded or found no USB bus at all."""


class DeviceGone(UsbError):
    """The device was unplugged (or reset away) while in use."""


class UsbTimeout(UsbError):
    pass


class UsbPipeError(UsbError):
    """The endpoint answered STALL."""


class UsbAccessDenied(UsbError):
    pass


class UsbBusy(UsbError):
    """Another driver (usually the gspca_kinect kernel module) holds the interface."""


@dataclass(frozen=True)
class UsbDeviceInfo:
    vendor_id: int
    product_id: int
    bcd_device: int
    bus: int
    address: int
    port_numbers: tuple[int, ...] = ()
    num_interfaces: int = 1          # of the active configuration

    @property
    def parent_key(self) -> tuple[int, tuple[int, ...]]:
        """Devices of one Kinect sit behind the same internal hub: same bus, same parent ports."""
        return (self.bus, self.port_numbers[:-1])

    @property
    def location(self) -> str:
        return f"bus {self.bus:03d} address {self.address:03d}"


class IsoPacket(NamedTuple):
    """One isochronous packet slot: status 0 = completed; data already cut to actual length."""
    status: int
    data: bytes | bytearray | memoryview


ISO_OK = 0

PacketCallback = Callable[[Sequence[IsoPacket]], None]
ErrorCallback = Callable[[UsbError], None]


class IsoStream(abc.ABC):
    """Isochronous IN transfers kept queued; each completed transfer goes to `on_packets`
    (on the transport's own thread) and is resubmitted at once."""

    @abc.abstractmethod
    def stop(self, timeout_s: float = 1.0) -> None:
        """Cancel every queued transfer and wait (at most timeout_s) for them to come back."""

    @property
    @abc.abstractmethod
    def running(self) -> bool: ...


class DeviceHandle(abc.ABC):
    """An opened USB device. All timeouts are in milliseconds and always finite."""

    info: UsbDeviceInfo

    @abc.abstractmethod
    def serial_number(self) -> str | None: ...

    @abc.abstractmethod
    def kernel_driver_active(self, interface: int) -> bool: ...

    @abc.abstractmethod
    def detach_kernel_driver(self, interface: int) -> None: ...

    @abc.abstractmethod
    def attach_kernel_driver(self, interface: int) -> None: ...

    @abc.abstractmethod
    def claim_interface(self, interface: int) -> None: ...

    @abc.abstractmethod
    def release_interface(self, interface: int) -> None: ...

    @abc.abstractmethod
    def set_alt_setting(self, interface: int, alt: int) -> None: ...

    @abc.abstractmethod
    def control_out(self, request_type: int, request: int, value: int, index: int,
                    data: bytes, timeout_ms: int) -> int: ...

    @abc.abstractmethod
    def control_in(self, request_type: int, request: int, value: int, index: int,
                   length: int, timeout_ms: int) -> bytes: ...

    @abc.abstractmethod
    def bulk_out(self, endpoint: int, data: bytes, timeout_ms: int) -> int: ...

    @abc.abstractmethod
    def bulk_in(self, endpoint: int, length: int, timeout_ms: int) -> bytes: ...

    @abc.abstractmethod
    def max_iso_packet_size(self, endpoint: int) -> int:
        """wMaxPacketSize x transactions per microframe, or <= 0 when libusb cannot tell."""

    @abc.abstractmethod
    def start_iso(self, endpoint: int, packet_size: int, transfers: int,
                  packets_per_transfer: int, on_packets: PacketCallback,
                  on_error: ErrorCallback) -> IsoStream: ...

    @abc.abstractmethod
    def close(self) -> None: ...


class Transport(abc.ABC):
    name: str = "usb"

    @abc.abstractmethod
    def list_devices(self, vendor_id: int | None = None) -> list[UsbDeviceInfo]:
        """Devices on the bus now. Raises UsbUnavailable when there is no bus to look at."""

    @abc.abstractmethod
    def open(self, info: UsbDeviceInfo) -> DeviceHandle: ...

    def close(self) -> None:
        """Release the transport's own resources (libusb contexts)."""
