"""The real USB transport.

pyusb does enumeration, and control and bulk transfers on the motor and audio devices. The
camera device is opened with python-libusb1 (`usb1`), because depth streaming needs several
isochronous transfers queued at once and pyusb has one blocking transfer at a time (see
docs/sensor.md for the measurement). Each device lives in exactly one library's handle: an
interface can be claimed by only one.

Both libraries load the libusb shared library bundled by the `libusb-package` wheel, so a plain
`pip install` works on a machine without a system libusb; pyusb would not find it by itself.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import threading

from . import protocol as P
from .transport import (DeviceGone, DeviceHandle, ErrorCallback, IsoPacket, IsoStream,
                        PacketCallback, Transport, UsbAccessDenied, UsbBusy, UsbDeviceInfo,
                        UsbError, UsbPipeError, UsbTimeout, UsbUnavailable)

_UDEV_HINT = ("install the udev rule: sudo cp systemd/60-kinect.rules /etc/udev/rules.d/ && "
              "sudo udevadm control --reload-rules && sudo udevadm trigger, then replug the "
              "Kinect (or run as a member of the plugdev group)")
_BUSY_HINT = ("the gspca_kinect kernel driver (or another program) holds it: run "
              "`sudo modprobe -r gspca_kinect` and install systemd/blacklist-gspca-kinect.conf "
              "into /etc/modprobe.d/")


def library_path() -> str | None:
    try:
        import libusb_package
    except ImportError:
        return None
    path = libusb_package.get_library_path()
    return None if path is None else str(path)


def _pyusb_backend():
    try:
        import usb.backend.libusb1 as libusb1_backend
    except ImportError as exc:
        raise UsbUnavailable("pyusb is not installed", hint="pip install pyusb") from exc
    path = library_path()
    backend = libusb1_backend.get_backend(
        find_library=(lambda _name: path) if path else None)
    if backend is None:
        raise UsbUnavailable("libusb could not be loaded",
                             hint="pip install libusb-package (it bundles libusb), or install "
                                  "your system's libusb-1.0 package")
    return backend


def _translate_pyusb(exc, what: str) -> UsbError:
    code = getattr(exc, "errno", None)
    backend_code = getattr(exc, "backend_error_code", None)
    text = f"{what}: {exc}"
    if code == errno.ETIMEDOUT or backend_code == -7:
        return UsbTimeout(text)
    if code == errno.ENODEV or backend_code == -4:
        return DeviceGone(text, hint="plug the Kinect back in")
    if code == errno.EACCES or backend_code == -3:
        return UsbAccessDenied(text, hint=_UDEV_HINT)
    if code == errno.EBUSY or backend_code == -6:
        return UsbBusy(text, hint=_BUSY_HINT)
    if code == errno.EPIPE or backend_code == -9:
        return UsbPipeError(text)
    return UsbError(text)


class _PyusbHandle(DeviceHandle):
    """Motor and audio devices (control and bulk only)."""

    def __init__(self, device, info: UsbDeviceInfo):
        self.dev = device
        self.info = info
        self._claimed: set[int] = set()

    def _call(self, what, fn, *args):
        import usb.core
        try:
            return fn(*args)
        except usb.core.USBTimeoutError as exc:
            raise UsbTimeout(f"{what} timed out") from exc
        except usb.core.USBError as exc:
            raise _translate_pyusb(exc, what) from exc

    def serial_number(self):
        import usb.util
        return self._call("reading the serial number",
                          lambda: usb.util.get_string(self.dev, self.dev.iSerialNumber)
                          if self.dev.iSerialNumber else None)

    def kernel_driver_active(self, interface):
        return bool(self._call("checking the kernel driver", self.dev.is_kernel_driver_active,
                               interface))

    def detach_kernel_driver(self, interface):
        self._call("detaching the kernel driver", self.dev.detach_kernel_driver, interface)

    def attach_kernel_driver(self, interface):
        self._call("re-attaching the kernel driver", self.dev.attach_kernel_driver, interface)

    def claim_interface(self, interface):
        import usb.util
        self._call(f"claiming interface {interface}", usb.util.claim_interface, self.dev,
                   interface)
        self._claimed.add(interface)

    def release_interface(self, interface):
        import usb.util
        if interface in self._claimed:
            self._claimed.discard(interface)
            self._call(f"releasing interface {interface}", usb.util.release_interface, self.dev,
                       interface)

    def set_alt_setting(self, interface, alt):
        self._call("setting the alternate setting", self.dev.set_interface_altsetting,
                   interface, alt)

    def control_out(self, request_type, request, value, index, data, timeout_ms):
        return self._call(f"control request 0x{request:02x}", self.dev.ctrl_transfer,
                          request_type, request, value, index, bytes(data), int(timeout_ms))

    def control_in(self, request_type, request, value, index, length, timeout_ms):
        return bytes(self._call(f"control request 0x{request:02x}", self.dev.ctrl_transfer,
                                request_type, request, value, index, length, int(timeout_ms)))

    def bulk_out(self, endpoint, data, timeout_ms):
        return self._call(f"bulk write to 0x{endpoint:02x}", self.dev.write, endpoint,
                          bytes(data), int(timeout_ms))

    def bulk_in(self, endpoint, length, timeout_ms):
        return bytes(self._call(f"bulk read from 0x{endpoint:02x}", self.dev.read, endpoint,
                                length, int(timeout_ms)))

    def max_iso_packet_size(self, endpoint):
        return 0

    def start_iso(self, *args, **kwargs):
        raise UsbError("isochronous streaming is only done on the camera device")

    def close(self):
        import usb.util
        for iface in list(self._claimed):
            with contextlib.suppress(UsbError):
                self.release_interface(iface)
        with contextlib.suppress(Exception):
            usb.util.dispose_resources(self.dev)


def _usb1():
    try:
        import usb1
    except ImportError as exc:
        raise UsbError("streaming from a real Kinect needs python-libusb1",
                       hint="pip install 'libusb1>=1.6.1'") from exc
    path = library_path()
    if path:
        # must happen before the first USBContext; later calls with the same library are no-ops
        if not usb1.loadLibrary(ctypes.CDLL(path)):
            pass      # already loaded (by an earlier context): fine
    return usb1


def _translate_usb1(exc, what: str) -> UsbError:
    usb1 = _usb1()
    text = f"{what}: {exc}"
    if isinstance(exc, usb1.USBErrorTimeout):
        return UsbTimeout(text)
    if isinstance(exc, usb1.USBErrorNoDevice):
        return DeviceGone(text, hint="plug the Kinect back in")
    if isinstance(exc, usb1.USBErrorAccess):
        return UsbAccessDenied(text, hint=_UDEV_HINT)
    if isinstance(exc, usb1.USBErrorBusy):
        return UsbBusy(text, hint=_BUSY_HINT)
    if isinstance(exc, usb1.USBErrorPipe):
        return UsbPipeError(text)
    return UsbError(text)


class _Usb1IsoStream(IsoStream):
    """libfreenect's scheme: N transfers of M packets always queued, resubmitted from the
    completion callback, events handled by one thread with a short timeout so stop() and
    unplug are noticed promptly."""

    def __init__(self, handle, context, endpoint, packet_size, transfers, packets,
                 on_packets: PacketCallback, on_error: ErrorCallback):
        usb1 = _usb1()
        self._usb1 = usb1
        self._context = context
        self._on_packets = on_packets
        self._on_error = on_error
        self._stop = threading.Event()
        self._pending = 0
        self._lock = threading.Lock()
        self._errored = False
        self._transfers = []
        for _ in range(transfers):
            t = handle.getTransfer(iso_packets=packets)
            t.setIsochronous(endpoint, packet_size * packets, callback=self._callback)
            self._transfers.append(t)
        for t in self._transfers:
            t.submit()
            self._pending += 1
        self._thread = threading.Thread(target=self._events, name="kinect-usb-events",
                                        daemon=True)
        self._thread.start()

    @property
    def running(self):
        return self._thread.is_alive()

    def _callback(self, transfer):
        usb1 = self._usb1
        status = transfer.getStatus()
        with self._lock:
            self._pending -= 1
        if status == usb1.TRANSFER_CANCELLED or self._stop.is_set():
            return
        if status == usb1.TRANSFER_NO_DEVICE:
            self._fail(DeviceGone("the Kinect was unplugged while streaming depth",
                                  hint="plug it back in; the stream restarts when it "
                                       "reappears"))
            return
        if status == usb1.TRANSFER_COMPLETED:
            try:
                self._on_packets([IsoPacket(s, b) for s, b in transfer.iterISO()])
            except Exception as exc:       # never let a parser bug kill the event thread
                self._fail(UsbError(f"processing depth packets failed: {exc!r}"))
                return
        # libfreenect resubmits on every other error too (a transfer-level hiccup)
        try:
            transfer.submit()
            with self._lock:
                self._pending += 1
        except usb1.USBErrorNoDevice:
            self._fail(DeviceGone("the Kinect was unplugged while streaming depth"))
        except usb1.USBError as exc:
            self._fail(_translate_usb1(exc, "resubmitting a depth transfer"))

    def _fail(self, error):
        if not self._errored:
            self._errored = True
            self._stop.set()
            self._on_error(error)

    def _events(self):
        while not self._stop.is_set():
            try:
                self._context.handleEventsTimeout(0.1)
            except self._usb1.USBErrorInterrupted:
                continue
            except self._usb1.USBError as exc:
                self._fail(_translate_usb1(exc, "handling USB events"))
        # drain: cancel what is still queued and let the callbacks run, within a bound
        for t in self._transfers:
            with contextlib.suppress(Exception):
                if t.isSubmitted():
                    t.cancel()
        for _ in range(20):
            with self._lock:
                if self._pending <= 0:
                    break
            with contextlib.suppress(Exception):
                self._context.handleEventsTimeout(0.05)

    def stop(self, timeout_s: float = 1.0):
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)


class _Usb1Handle(DeviceHandle):
    """The camera device, in python-libusb1 for queued isochronous transfers."""

    def __init__(self, context, device, info: UsbDeviceInfo):
        self._context = context
        self._device = device
        self.info = info
        try:
            self.h = device.open()
        except Exception as exc:
            raise _translate_usb1(exc, f"opening the Kinect camera at {info.location}") from exc
        self._claimed: set[int] = set()
        self._streams: list[_Usb1IsoStream] = []

    def _call(self, what, fn, *args):
        usb1 = _usb1()
        try:
            return fn(*args)
        except usb1.USBError as exc:
            raise _translate_usb1(exc, what) from exc

    def serial_number(self):
        return self._call("reading the serial number", self.h.getSerialNumber)

    def kernel_driver_active(self, interface):
        return bool(self._call("checking the kernel driver", self.h.kernelDriverActive,
                               interface))

    def detach_kernel_driver(self, interface):
        self._call("detaching the kernel driver", self.h.detachKernelDriver, interface)

    def attach_kernel_driver(self, interface):
        self._call("re-attaching the kernel driver", self.h.attachKernelDriver, interface)

    def claim_interface(self, interface):
        self._call(f"claiming interface {interface}", self.h.claimInterface, interface)
        self._claimed.add(interface)

    def release_interface(self, interface):
        if interface in self._claimed:
            self._claimed.discard(interface)
            self._call(f"releasing interface {interface}", self.h.releaseInterface, interface)

    def set_alt_setting(self, interface, alt):
        self._call("setting the alternate setting", self.h.setInterfaceAltSetting, interface,
                   alt)

    def control_out(self, request_type, request, value, index, data, timeout_ms):
        return self._call(f"control request 0x{request:02x}", self.h.controlWrite,
                          request_type, request, value, index, bytes(data), int(timeout_ms))

    def control_in(self, request_type, request, value, index, length, timeout_ms):
        return bytes(self._call(f"control request 0x{request:02x}", self.h.controlRead,
                                request_type, request, value, index, length, int(timeout_ms)))

    def bulk_out(self, endpoint, data, timeout_ms):
        return self._call(f"bulk write to 0x{endpoint:02x}", self.h.bulkWrite, endpoint,
                          bytes(data), int(timeout_ms))

    def bulk_in(self, endpoint, length, timeout_ms):
        return bytes(self._call(f"bulk read from 0x{endpoint:02x}", self.h.bulkRead, endpoint,
                                length, int(timeout_ms)))

    def max_iso_packet_size(self, endpoint):
        try:
            return int(self._device.getMaxISOPacketSize(endpoint))
        except Exception:
            return 0

    def start_iso(self, endpoint, packet_size, transfers, packets_per_transfer, on_packets,
                  on_error):
        try:
            stream = _Usb1IsoStream(self.h, self._context, endpoint, packet_size, transfers,
                                    packets_per_transfer, on_packets, on_error)
        except _usb1().USBError as exc:
            raise _translate_usb1(exc, "starting the depth stream") from exc
        self._streams.append(stream)
        return stream

    def close(self):
        for s in self._streams:
            s.stop()
        for iface in list(self._claimed):
            with contextlib.suppress(UsbError):
                self.release_interface(iface)
        with contextlib.suppress(Exception):
            self.h.close()


class LibusbTransport(Transport):
    name = "libusb"

    def __init__(self):
        self._backend = None
        self._usb1_context = None
        self._lock = threading.Lock()

    def _pyusb(self):
        if self._backend is None:
            self._backend = _pyusb_backend()
        return self._backend

    def list_devices(self, vendor_id=None):
        import usb.core
        backend = self._pyusb()
        try:
            kwargs = {} if vendor_id is None else {"idVendor": vendor_id}
            devices = list(usb.core.find(find_all=True, backend=backend, **kwargs))
        except usb.core.NoBackendError as exc:
            raise UsbUnavailable("libusb could not be loaded", hint="pip install libusb-package"
                                 ) from exc
        except usb.core.USBError as exc:
            raise UsbUnavailable(f"libusb found no USB bus to look at ({exc})",
                                 hint="on a container or VM, pass the USB bus through "
                                      "(/dev/bus/usb)") from exc
        infos = []
        for d in devices:
            try:
                ports = tuple(d.port_numbers or ())
            except Exception:
                ports = ()
            try:
                interfaces = d.get_active_configuration().bNumInterfaces
            except Exception:
                try:         # not configured or not permitted: the descriptor still says
                    interfaces = d[0].bNumInterfaces
                except Exception:
                    interfaces = 1
            infos.append(UsbDeviceInfo(d.idVendor, d.idProduct, d.bcdDevice, d.bus, d.address,
                                       ports, interfaces))
        return infos

    def _find_pyusb(self, info):
        import usb.core
        dev = usb.core.find(backend=self._pyusb(), idVendor=info.vendor_id,
                            idProduct=info.product_id, bus=info.bus, address=info.address)
        if dev is None:
            raise DeviceGone(f"no device at {info.location} any more (unplugged?)",
                             hint="plug the Kinect back in and try again")
        return dev

    def open(self, info):
        if info.product_id in P.CAMERA_PIDS:
            usb1 = _usb1()
            with self._lock:
                if self._usb1_context is None:
                    try:
                        self._usb1_context = usb1.USBContext()
                        self._usb1_context.open()
                    except usb1.USBError as exc:
                        raise UsbUnavailable(f"libusb could not start ({exc})") from exc
            for dev in self._usb1_context.getDeviceIterator(skip_on_error=True):
                if dev.getBusNumber() == info.bus and dev.getDeviceAddress() == info.address:
                    return _Usb1Handle(self._usb1_context, dev, info)
            raise DeviceGone(f"no device at {info.location} any more (unplugged?)",
                             hint="plug the Kinect back in and try again")
        dev = self._find_pyusb(info)
        handle = _PyusbHandle(dev, info)
        # pyusb opens lazily; touch the device now so permission problems show here
        try:
            handle.serial_number()
        except UsbAccessDenied:
            raise
        except UsbError:
            pass
        return handle

    def close(self):
        ctx, self._usb1_context = self._usb1_context, None
        if ctx is not None:
            with contextlib.suppress(Exception):
                ctx.close()
