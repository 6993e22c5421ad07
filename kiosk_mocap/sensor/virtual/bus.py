"""The host side of the virtual bus: `VirtualTransport` lists and opens the virtual devices,
`VirtualHandle` is an open device, and the isochronous stream fills queued transfers
microframe by microframe.

In `realtime` mode microframes follow the wall clock and a packet is lost when no transfer is
queued at its microframe, as on a real bus. Otherwise the bus runs exactly as fast as the host
keeps transfers queued ("as fast as the reader takes them").
"""

from __future__ import annotations

import threading
import time
from collections import deque

from .. import protocol as P
from ..transport import (DeviceGone, DeviceHandle, ErrorCallback, IsoPacket, IsoStream,
                         PacketCallback, Transport, UsbAccessDenied, UsbBusy, UsbDeviceInfo,
                         UsbError, UsbPipeError)
from .devices import ISO_STATUS_ERROR, _Camera, _VirtualDevice
from .kinect import VirtualKinect

class _Transfer:
    __slots__ = ("packets", "size", "ready_mf")

    def __init__(self, size: int):
        self.size = size
        self.packets: list[IsoPacket] = []
        self.ready_mf = 0            # the first microframe it can take (after resubmission)


class _VirtualIsoStream(IsoStream):
    """The host controller's view: queued transfers filled microframe by microframe."""

    def __init__(self, kinect: VirtualKinect, transfers: int, packets_per_transfer: int,
                 packet_size: int, on_packets: PacketCallback, on_error: ErrorCallback):
        self.k = kinect
        self.packet_size = packet_size
        self.on_packets = on_packets
        self.on_error = on_error
        self.queued: deque[_Transfer] = deque(_Transfer(packets_per_transfer)
                                              for _ in range(transfers))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="virtual-kinect-iso", daemon=True)
        self._state = {"ts0": kinect._rng.randrange(1 << 32)}
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout_s: float = 1.0) -> None:
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        k = self.k
        mf = 0
        t0 = time.monotonic()
        per_loop = sum(t.size for t in self.queued)
        while not self._stop.is_set():
            completed: list[_Transfer] = []
            with k.lock:
                if not k.connected:
                    break
                target = int((time.monotonic() - t0) * P.MICROFRAMES_PER_SECOND) \
                    if k.realtime else mf + per_loop
                stalled = time.monotonic() < k._stall_until
                while mf < target and not stalled:
                    pkt = k._microframe(mf, self._state)
                    mf += 1
                    if self.queued and self.queued[0].ready_mf < mf:
                        t = self.queued[0]
                        if len(pkt.data) > self.packet_size:     # babble: the slot overflows
                            pkt = IsoPacket(ISO_STATUS_ERROR, b"")
                        t.packets.append(pkt)
                        if len(t.packets) == t.size:
                            # Handed to the host at once, as libusb calls back per transfer:
                            # a slow frame source that keeps the clock ahead of us must not
                            # hold completed transfers back (and starve the host) meanwhile.
                            completed.append(self.queued.popleft())
                            break
                    elif pkt.data:
                        k.stats.packets_unqueued += 1
                    if self._state.pop("unplug", False):
                        break
                unplug_now = "unplug" in self._state or (
                    k.faults.unplug_after_frames is not None
                    and k.stats.frames_sent >= k.faults.unplug_after_frames)
                if stalled and not k.realtime:
                    t0 = time.monotonic() - mf / P.MICROFRAMES_PER_SECOND
                idle = stalled or (k.realtime and mf >= target)
            for t in completed:
                if self._stop.is_set():
                    break
                handed = time.monotonic()
                try:
                    self.on_packets(t.packets)
                finally:
                    t.packets = []
                    # Resubmitted once the host is done with it: in real time the microframes
                    # of the host's work find no room in this transfer (the next queued one
                    # takes them, if there is one), as on a real bus.
                    if k.realtime:
                        t.ready_mf = mf + int((time.monotonic() - handed) * P.MICROFRAMES_PER_SECOND)
                    self.queued.append(t)
            if unplug_now:
                k.faults.unplug_after_frames = None
                k.unplug()
            if idle:                               # nothing due yet
                time.sleep(0.001)
        if not k.connected and not self._stop.is_set():
            self.on_error(DeviceGone("the Kinect was unplugged while streaming depth",
                                     hint="plug it back in; the stream restarts when it "
                                          "reappears"))


class VirtualHandle(DeviceHandle):
    def __init__(self, device: _VirtualDevice):
        self.device = device
        self.kinect = device.kinect
        self.generation = device.kinect.generation
        self.info = device.info
        self.closed = False
        self.streams: list[_VirtualIsoStream] = []

    def _check(self) -> None:
        k = self.kinect
        if self.closed:
            raise UsbError("the USB device handle is already closed")
        if not k.connected or k.generation != self.generation:
            raise DeviceGone(f"the Kinect at {self.info.location} is gone (unplugged)",
                             hint="plug it back in and run the command again")

    def serial_number(self) -> str | None:
        self._check()
        return self.device.serial()

    def kernel_driver_active(self, interface: int) -> bool:
        self._check()
        return isinstance(self.device, _Camera) and interface == 0 and \
            self.device.kernel_driver_bound

    def detach_kernel_driver(self, interface: int) -> None:
        self._check()
        if isinstance(self.device, _Camera) and interface == 0:
            self.device.kernel_driver_bound = False

    def attach_kernel_driver(self, interface: int) -> None:
        self._check()
        if isinstance(self.device, _Camera) and interface == 0 and self.kinect.gspca_bound:
            self.device.kernel_driver_bound = True

    def claim_interface(self, interface: int) -> None:
        self._check()
        d = self.device
        if interface >= d.interfaces:
            raise UsbError(f"interface {interface} does not exist on {self.info.location}")
        if isinstance(d, _Camera) and d.kernel_driver_bound:
            raise UsbBusy(f"the camera at {self.info.location} is busy: the gspca_kinect kernel "
                          "driver holds interface 0",
                          hint="run `sudo modprobe -r gspca_kinect` or install "
                               "systemd/blacklist-gspca-kinect.conf")
        owner = d.claimed.get(interface)
        if owner is not None and owner is not self:
            raise UsbBusy(f"interface {interface} of {self.info.location} is claimed by "
                          "another program", hint="close the other program using the Kinect")
        d.claimed[interface] = self

    def release_interface(self, interface: int) -> None:
        if self.device.claimed.get(interface) is self:
            del self.device.claimed[interface]

    def set_alt_setting(self, interface: int, alt: int) -> None:
        self._check()
        if self.device.claimed.get(interface) is not self:
            raise UsbError(f"interface {interface} must be claimed before choosing its "
                           "alternate setting")
        max_alt = 1 if isinstance(self.device, _Camera) and self.kinect.model == P.MODEL_K4W \
            else 0
        if alt > max_alt:
            raise UsbPipeError(f"alternate setting {alt} does not exist")
        self.device.alt[interface] = alt

    def control_out(self, request_type, request, value, index, data, timeout_ms) -> int:
        return self._control(request_type, request, value, index, bytes(data), 0, timeout_ms)

    def control_in(self, request_type, request, value, index, length, timeout_ms) -> bytes:
        return bytes(self._control(request_type, request, value, index, b"", length,
                                   timeout_ms))

    def _control(self, request_type, request, value, index, data, length, timeout_ms):
        if not timeout_ms or timeout_ms <= 0:
            raise ValueError("control transfers need a finite timeout")
        with self.kinect.lock:
            self._check()
            if self.kinect.faults.stall_control > 0:
                self.kinect.faults.stall_control -= 1
                raise UsbPipeError(f"control request 0x{request:02x} to {self.info.location} "
                                   "stalled")
            return self.device.control(self, request_type, request, value, index, data, length,
                                       timeout_ms)

    def bulk_out(self, endpoint, data, timeout_ms) -> int:
        with self.kinect.lock:
            self._check()
            return self.device.bulk_out(endpoint, data, timeout_ms)

    def bulk_in(self, endpoint, length, timeout_ms) -> bytes:
        self._check()
        return self.device.bulk_in(endpoint, length, timeout_ms)

    def max_iso_packet_size(self, endpoint: int) -> int:
        self._check()
        return P.ISO_PACKET_SIZE_FALLBACK if isinstance(self.device, _Camera) and \
            endpoint in (P.EP_DEPTH, P.EP_VIDEO) else 0

    def start_iso(self, endpoint, packet_size, transfers, packets_per_transfer, on_packets,
                  on_error) -> IsoStream:
        self._check()
        d = self.device
        if not isinstance(d, _Camera) or endpoint != P.EP_DEPTH:
            raise UsbError(f"endpoint 0x{endpoint:02x} is not a depth endpoint this virtual "
                           "device streams")
        if d.claimed.get(0) is not self:
            raise UsbError("interface 0 must be claimed before streaming")
        if d.alt.get(0, 0) != d.iso_endpoints_alt:
            raise UsbPipeError(f"endpoint 0x{endpoint:02x} has no bandwidth in alternate "
                               f"setting {d.alt.get(0, 0)} (Kinect for Windows needs 1)")
        if packet_size < 1760:
            raise UsbError(f"isochronous packets of {packet_size} bytes cannot hold the "
                           "1760-byte depth packets")
        stream = _VirtualIsoStream(self.kinect, transfers, packets_per_transfer, packet_size,
                                   on_packets, on_error)
        self.streams.append(stream)
        return stream

    def close(self) -> None:
        if self.closed:
            return
        for s in self.streams:
            s.stop()
        for iface in list(self.device.claimed):
            self.release_interface(iface)
        self.closed = True


class VirtualTransport(Transport):
    name = "virtual"

    def __init__(self, *kinects: VirtualKinect):
        self.kinects = list(kinects)

    def list_devices(self, vendor_id: int | None = None) -> list[UsbDeviceInfo]:
        infos = []
        for k in self.kinects:
            with k.lock:
                if k.connected:
                    infos.extend(d.info for d in k.devices)
        return [i for i in infos if vendor_id is None or i.vendor_id == vendor_id]

    def open(self, info: UsbDeviceInfo) -> DeviceHandle:
        for k in self.kinects:
            with k.lock:
                if not k.connected:
                    continue
                for d in k.devices:
                    if d.address == info.address and k.bus == info.bus:
                        if k.access_denied:
                            raise UsbAccessDenied(
                                f"no permission to open the Kinect at {info.location}",
                                hint="install the udev rule: sudo cp systemd/60-kinect.rules "
                                     "/etc/udev/rules.d/ && sudo udevadm control "
                                     "--reload-rules && sudo udevadm trigger, then replug")
                        return VirtualHandle(d)
        raise DeviceGone(f"no device at {info.location} any more (unplugged?)",
                         hint="plug the Kinect back in and try again")

    def close(self) -> None:
        for k in self.kinects:
            k.close()
