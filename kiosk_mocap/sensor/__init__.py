"""The Kinect v1 over USB: transport seam, protocol driver, virtual Kinect, depth maths.

Public API:
- transport: `Transport`, `DeviceHandle`, `IsoStream`, `IsoPacket`, `UsbDeviceInfo` and the
  `UsbError` family (`transport`); `LibusbTransport` (`libusb`); `VirtualTransport`
  (`virtual`).
- driver: `Kinect.open(transport)`, `find_kinects`, `wait_for_kinect` (`kinect`);
  `DepthStream.read()` -> `DepthFrame` (`stream`).
- virtual Kinect: `VirtualKinect(model, source, realtime=..., faults=Faults(...))`.
- frame sources: `FrameSource`, `SourceFrame`, `TestPattern`, `ArraySource`,
  `FakenectSource` (`sources`).
- depth maths: `unpack_11bit`, `pack_11bit`, `raw_to_mm_table`, `DepthCalibration`,
  `DepthIntrinsics` (`depth`).
Submodules are imported on use so `import kiosk_mocap.sensor` stays cheap.
"""
