"""`CapturePort`: a stand-in for the SDK's PortHandler, for running the SDK's own packet handlers
(Protocol 1.0 and 2.0) against pantilt's codecs without a port."""
from __future__ import annotations


class CapturePort:
    """The part of the SDK's PortHandler its packet handlers use: records what is written, and
    answers reads from `reply`."""

    def __init__(self, reply: bytes = b""):
        self.sent: list[bytes] = []
        self.reply = bytearray(reply)
        self.is_using = False
        self.baudrate = 1_000_000

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.sent.append(bytes(packet))
        return len(packet)

    def readPort(self, length):
        out, self.reply = list(self.reply[:length]), self.reply[length:]
        return out

    def getBytesAvailable(self):
        return len(self.reply)

    def setPacketTimeout(self, length):
        pass

    def setPacketTimeoutMillis(self, ms):
        pass

    def isPacketTimeout(self):
        return not self.reply
