"""The byte layout of a cyclic PDO, from its mapping, for ``struct`` (issue 14, item 7).

canopen's PDO machinery (``PdoMap``: a lock, a condition and callbacks per frame, bit
fields handled variable by variable) configures the mapping and reads it back; the
cyclic path then packs and unpacks the 8 bytes with one precompiled ``struct.Struct``
built here from that same mapping, so the frames always follow what the drive was
configured with.  Only whole-byte, byte-aligned entries are supported (the CiA 402
objects all are).
"""

import dataclasses
import struct

from canopen import objectdictionary


@dataclasses.dataclass(frozen=True)
class PdoLayout:
    """One PDO's COB-ID, transmission type and mapped objects, with their struct.

    ``entries`` are (index, sub-index, bits) in frame order.
    """

    cob_id: int
    transmission_type: int
    entries: tuple
    codec: struct.Struct

    @classmethod
    def from_mapping(cls, cob_id, transmission_type, entries, od):
        """The layout of ``entries`` ((index, sub-index, bits), frame order) with the data
        types of object dictionary ``od``.  ValueError for an entry that is not a whole
        number of bytes of its type, or an object ``od`` lacks."""
        chars = []
        for index, subindex, bits in entries:
            try:
                var = od[index]
                if not isinstance(var, objectdictionary.ODVariable):
                    var = var[subindex]
            except KeyError:
                raise ValueError(f"PDO 0x{cob_id:03X} maps 0x{index:04X}:{subindex:02X}, "
                                 "which the object dictionary does not have") from None
            fmt = var.STRUCT_TYPES.get(var.data_type)
            if fmt is None or fmt.size * 8 != bits:
                raise ValueError(f"PDO 0x{cob_id:03X} maps 0x{index:04X}:{subindex:02X} with "
                                 f"{bits} bits, not a whole number of its type's bytes")
            chars.append(fmt.format[-1])
        codec = struct.Struct("<" + "".join(chars))
        if codec.size > 8:
            raise ValueError(f"PDO 0x{cob_id:03X} maps {codec.size} bytes (classic CAN: 8)")
        return cls(cob_id, transmission_type, tuple(entries), codec)

    @classmethod
    def from_pdo_map(cls, pdo_map):
        """The layout of a canopen ``PdoMap`` as read from the node (``read()``)."""
        entries = tuple((v.index, v.subindex, v.length) for v in pdo_map.map if v.length)
        return cls.from_mapping(pdo_map.cob_id, pdo_map.trans_type, entries,
                                pdo_map.pdo_node.node.object_dictionary)

    @property
    def objects(self):
        """The mapped (index, sub-index) pairs, frame order."""
        return tuple((i, s) for i, s, _ in self.entries)

    def _order(self, objects):
        objects = tuple((o, 0) if isinstance(o, int) else tuple(o) for o in objects)
        if sorted(objects) != sorted(self.objects):
            have = ", ".join(f"0x{i:04X}:{s:02X}" for i, s in self.objects) or "nothing"
            want = ", ".join(f"0x{i:04X}:{s:02X}" for i, s in objects)
            raise ValueError(f"PDO 0x{self.cob_id:03X} maps {have}; expected {want}")
        return [objects.index(o) for o in self.objects]

    def packer(self, objects):
        """A function ``pack(*values) -> bytes`` taking the values of ``objects`` (indices
        or (index, sub-index) pairs) in that order, whatever the frame order.
        ValueError when the mapping holds other objects."""
        order = self._order(objects)
        pack = self.codec.pack
        if order == list(range(len(order))):
            return pack
        return lambda *values: pack(*[values[k] for k in order])

    def unpacker(self, objects):
        """A function ``unpack(data) -> tuple`` of the values of ``objects``, that order."""
        order = self._order(objects)
        unpack = self.codec.unpack
        if order == list(range(len(order))):
            return unpack
        where = [order.index(k) for k in range(len(order))]
        return lambda data: tuple(unpack(data)[w] for w in where)
