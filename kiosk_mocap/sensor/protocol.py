"""Kinect v1 USB protocol constants and the byte layouts of its messages.

Everything here is a fact about the wire, shared by the driver and the virtual Kinect so the
two cannot drift apart. Sources are in ../shared/docs/kinect-usb-protocol.md (sections in
brackets below).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

VENDOR_MICROSOFT = 0x045E

# [1] product IDs
PID_CAMERA = 0x02AE          # 1414 and 1473
PID_K4W_CAMERA = 0x02BF
PID_MOTOR = 0x02B0           # 1414 only
PID_AUDIO = 0x02AD           # 1414 and 1473
PID_K4W_AUDIO = 0x02BE
PID_K4W_AUDIO_SDK = 0x02C3
PID_K4W_AUDIO_BETA = 0x02BB
PID_NUI_MOTOR_NEW = 0x02C2   # present on 1473/K4W, never opened (libfreenect does not either)
PID_KINECT_V2 = 0x02D9

CAMERA_PIDS = (PID_CAMERA, PID_K4W_CAMERA)
AUDIO_PIDS = (PID_AUDIO, PID_K4W_AUDIO, PID_K4W_AUDIO_SDK, PID_K4W_AUDIO_BETA)
ALL_KINECT_V1_PIDS = (PID_MOTOR, PID_AUDIO, PID_CAMERA, PID_NUI_MOTOR_NEW, PID_K4W_AUDIO,
                      PID_K4W_CAMERA, PID_K4W_AUDIO_SDK, PID_K4W_AUDIO_BETA)

# Only this bcdDevice on PID 0x02AE is the original 1414; libfreenect keys the model off it.
BCD_MODEL_1414 = 0x010B

MODEL_1414 = "1414"
MODEL_1473 = "1473"
MODEL_K4W = "K4W"
MODEL_NAMES = {MODEL_1414: "Xbox 360 Kinect (model 1414)",
               MODEL_1473: "Xbox 360 Kinect (model 1473)",
               MODEL_K4W: "Kinect for Windows (model 1517)"}

ZERO_SERIAL = "0000000000000000"


def camera_model(product_id: int, bcd_device: int) -> str:
    """Which sensor a camera device belongs to [1, 'Telling the models apart']."""
    if product_id == PID_K4W_CAMERA:
        return MODEL_K4W
    if product_id == PID_CAMERA and bcd_device == BCD_MODEL_1414:
        return MODEL_1414
    return MODEL_1473


# [2] camera control transfers
REQ_TYPE_OUT = 0x40
REQ_TYPE_IN = 0xC0
CMD_REQUEST = 0x00
REPLY_READ_SIZE = 0x200
COMMAND_MAGIC = b"GM"
REPLY_MAGIC = b"RB"
MAX_COMMAND_BYTES = 0x400

OP_READ_REGISTER = 0x02
OP_WRITE_REGISTER = 0x03
OP_FIXED_PARAMS = 0x04
OP_ALGORITHM_PARAMS = 0x16
OP_CMOS_REGISTER = 0x95

PARAM_CONST_SHIFT = 0x00
PARAM_REG_INFO = 0x40
PARAM_PAD_INFO = 0x41

ZERO_PLANE_REPLY_1414 = 322
ZERO_PLANE_REPLY_NEW = 334
ZERO_PLANE_OFFSET = 94

REG_PROJECTOR_CYCLE = 0x0105
REG_DEPTH_CONTROL = 0x0006
REG_DEPTH_FORMAT = 0x0012
REG_DEPTH_RESOLUTION = 0x0013
REG_DEPTH_FPS = 0x0014
REG_DEPTH_MIRROR = 0x0017
REG_VIDEO_CONTROL = 0x0005
REG_IR_BRIGHTNESS = 0x0015

DEPTH_START = 0x02
DEPTH_STOP = 0x00
DEPTH_FORMAT_11BIT = 0x03
DEPTH_FORMAT_10BIT = 0x02
RESOLUTION_640x480 = 0x01
FPS_30 = 0x1E

# libfreenect's order; the isochronous transfers are queued before the first write.
DEPTH_START_SEQUENCE = ((REG_PROJECTOR_CYCLE, 0x00), (REG_DEPTH_CONTROL, DEPTH_STOP),
                        (REG_DEPTH_FORMAT, DEPTH_FORMAT_11BIT),
                        (REG_DEPTH_RESOLUTION, RESOLUTION_640x480), (REG_DEPTH_FPS, FPS_30),
                        (REG_DEPTH_CONTROL, DEPTH_START), (REG_DEPTH_MIRROR, 0x00))

# [3] isochronous streaming
EP_VIDEO = 0x81
EP_DEPTH = 0x82
ISO_PACKET_SIZE_FALLBACK = 1920
ISO_TRANSFERS = 16            # libfreenect's Linux layout: 16 x 16 packets in flight
ISO_PACKETS_PER_TRANSFER = 16
HEADER_SIZE = 12
DEPTH_FLAG = 0x70
VIDEO_FLAG = 0x80
FLAG_START = 0x01
FLAG_MIDDLE = 0x02
FLAG_END = 0x05
DEPTH_PAYLOAD = 1748          # 1760-byte wire packets
VIDEO_PAYLOAD = 1908

WIDTH = 640
HEIGHT = 480
DEPTH_11BIT_FRAME_BYTES = WIDTH * HEIGHT * 11 // 8     # 422,400
DEPTH_10BIT_FRAME_BYTES = WIDTH * HEIGHT * 10 // 8     # 384,000
MICROFRAMES_PER_SECOND = 8000
FRAME_RATE = 30
# Inferred from libfreenect logs (~2.0e6 ticks between 30 Hz frames): a 60 MHz clock.
TIMESTAMP_HZ = 60_000_000

RAW_NO_READING = 2047
MM_MAX = 10000


def packets_per_frame(frame_bytes: int, payload: int = DEPTH_PAYLOAD) -> int:
    return -(-frame_bytes // payload)


HEADER = struct.Struct("<2sBBBBBBI")


@dataclass(frozen=True)
class PacketHeader:
    """The 12-byte header on every isochronous packet [3, 'Packet header']."""
    flag: int
    seq: int
    timestamp: int
    magic: bytes = REPLY_MAGIC

    def pack(self) -> bytes:
        return HEADER.pack(self.magic, 0, self.flag, 0, self.seq & 0xFF, 0, 0,
                           self.timestamp & 0xFFFFFFFF)

    @classmethod
    def unpack(cls, data: bytes) -> "PacketHeader":
        magic, _pad, flag, _u1, seq, _u2, _u3, ts = HEADER.unpack_from(data)
        return cls(flag=flag, seq=seq, timestamp=ts, magic=magic)


CMD_HEADER = struct.Struct("<2sHHH")


def pack_command(opcode: int, tag: int, payload: bytes) -> bytes:
    """A camera command: 'GM', payload length in words, opcode, tag, then the payload."""
    if len(payload) % 2:
        raise ValueError("camera command payloads are whole 16-bit words")
    if len(payload) > MAX_COMMAND_BYTES - CMD_HEADER.size:
        raise ValueError("camera command payload too long")
    return CMD_HEADER.pack(COMMAND_MAGIC, len(payload) // 2, opcode, tag & 0xFFFF) + payload


def pack_reply(opcode: int, tag: int, payload: bytes) -> bytes:
    return CMD_HEADER.pack(REPLY_MAGIC, len(payload) // 2, opcode, tag & 0xFFFF) + payload


def words(*values: int) -> bytes:
    return struct.pack(f"<{len(values)}H", *(v & 0xFFFF for v in values))


# [5] motor device (1414)
MOTOR_SET_TILT = 0x31
MOTOR_SET_LED = 0x06
MOTOR_READ_STATE = 0x32
MOTOR_STATE_BYTES = 10
TILT_LIMIT_DEG = 31.0
COUNTS_PER_G = 819
STANDARD_GRAVITY = 9.80665
TILT_STATUS_STOPPED = 0x00
TILT_STATUS_LIMIT = 0x01
TILT_STATUS_MOVING = 0x04

# [5] audio-device bulk protocol (1473 / K4W)
AUDIO_EP_OUT = 0x01
AUDIO_EP_IN = 0x81
AUDIO_CMD_MAGIC = 0x06022009
AUDIO_REPLY_MAGIC = 0x0A6FE000
AUDIO_CMD_LED = 0x10
AUDIO_CMD_TILT = 0x803B
AUDIO_CMD_STATE = 0x8032
AUDIO_STATE_BYTES = 104
AUDIO_FIRMWARE_INTERFACES = 2    # libfreenect: < 2 interfaces means no firmware uploaded yet

# LED colours by name -> (1414 motor code, 1473/K4W audio code)
LED_COLOURS = {
    "off": (0, 1),
    "green": (1, 3),
    "red": (2, 4),
    "yellow": (3, 3),               # the audio path has no yellow; libfreenect shows green
    "blink-green": (4, 2),
    "blink-red-yellow": (6, 1),     # unsupported on the audio path: libfreenect turns it off
}
