"""The frames' CRC-8 SAE J1850 (``wdpr_hil.can.protocol.crc8_j1850``), built on crccheck.

The frozen vectors below are the output of the hand-written implementation that
``crc8_j1850`` had before it was built on crccheck (bitwise table generation with
poly 0x1D, init 0xFF, xor-out 0xFF), computed on random payloads (numpy
``default_rng(20240611)``) of the lengths a frame's CRC covers: the id's low byte
plus 0..64 payload bytes.  At the change, that implementation and the new one gave
identical CRCs on 1000 such payloads and byte-identical frames for 4800 frames (both
variants, every frame kind).
"""

import numpy as np
import pytest
from crccheck.crc import Crc8SaeJ1850

from wdpr_hil.can.protocol import crc8_j1850

# (payload hex, CRC of the former hand-written implementation)
FROZEN_VECTORS = [
    ("", 0x00),
    ("fc", 0xD8),
    ("d8c0", 0x46),
    ("cbcd40edf0b3bbb0", 0x74),
    ("aad30510481b6cb2e8", 0xB4),
    ("0de1875f43cc402d75edc8b2c085601a70575a4025", 0xA6),
    ("8cdb77935ba5e17dc541d453bd7d6f12406f2a2dfb47c26e5ce726c31b38fa87c6", 0xA6),
    ("d120eb5d7e82ef8f8fa1b25074b2b074fc3cf408b9f7f7eee85f67d9e80f1b9ced27aa4867072891a975"
     "e968d296f71ec214f562c3a8a18befdfc9bc116abe1385", 0x9F),
]


def test_check_value_of_the_crc_catalogue():
    # CRC catalogue, CRC-8/SAE-J1850: check 0x4B for "123456789"
    assert crc8_j1850(b"123456789") == 0x4B
    assert Crc8SaeJ1850.calc(b"123456789") == 0x4B


@pytest.mark.parametrize("payload_hex, crc", FROZEN_VECTORS)
def test_same_crc_as_the_former_implementation(payload_hex, crc):
    assert crc8_j1850(bytes.fromhex(payload_hex)) == crc


def test_equals_crccheck_on_random_frames():
    rng = np.random.default_rng(7)
    for n in list(range(0, 66)) + [200]:
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc8_j1850(data) == Crc8SaeJ1850.calc(data), n
        # any start value, as crccheck's initvalue
        init = int(rng.integers(0, 256))
        assert crc8_j1850(data, init) == Crc8SaeJ1850.calc(data, initvalue=init), n


def test_accepts_bytes_like_payloads():
    data = bytes(range(20))
    assert crc8_j1850(bytearray(data)) == crc8_j1850(memoryview(data)) == crc8_j1850(data)
