"""Fast decoding of a bag's CDR messages (ROS-free): a decoder compiled per schema.

``mcap_ros2`` decodes field by field through three Python calls per number; a 4-sequence
pivot's bag (147 000 messages of the report's topics) took 7.2 s of CPU that way. Here each
schema of the bag (its ``ros2msg`` text, parsed by ``mcap_ros2``'s own parser) becomes Python
source: runs of fixed-size fields are read by one ``struct`` call, with their padding worked
out when the code is generated, and the alignment is computed only after a string or a
sequence. The decoded messages have the same fields and values as ``mcap_ros2``'s (numbers as
Python ints and floats, primitive sequences as lists, ``uint8[]`` as bytes, strings as str);
``test_cdr_decoding`` compares the two on messages rclpy serialized; every topic of a
step-over's and a pivot's bag decoded the same (checked once, 2026-12-18). Schemas this
does not handle (``wstring``, a field named like a Python keyword) give None from
:func:`compiled_decoder`, and big-endian data raises :class:`Unsupported`:
:func:`bag_decoder` then decodes with ``mcap_ros2``.
"""

from __future__ import annotations

import contextlib
import gc
import keyword
import struct

# name -> (struct code, size); as mcap_ros2: bool is a byte != 0, char a signed byte
PRIMITIVES = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('b', 1), 'int8': ('b', 1), 'uint8': ('B', 1),
    'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4), 'uint32': ('I', 4),
    'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
CDR_LE = 1    # the encapsulation kind in the second byte of a message


class Unsupported(Exception):
    """A schema with a field type this decoder does not handle."""


class DecodedMessage:
    """Base of the decoded message classes: fields in ``__slots__``, compared by value."""

    __slots__ = ()

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and all(
            getattr(self, f) == getattr(other, f) for f in self.__slots__)

    def __repr__(self) -> str:
        fields = ', '.join(f'{f}={getattr(self, f)!r}' for f in self.__slots__)
        return f'{type(self).__name__}({fields})'


class _Source:
    """The generated code of every message type of one schema."""

    def __init__(self, msgdefs: dict):
        self.msgdefs = msgdefs
        self.lines: list[str] = []
        self.names: dict[str, str] = {}    # 'pkg/Type' -> its decode function's name
        self.classes: dict[str, type] = {}

    def function(self, key: str) -> str:
        """The decode function of message type ``key`` (generated on first use)."""
        if key not in self.names:
            msgdef = self.msgdefs.get(key)
            if msgdef is None:
                raise Unsupported(f'no definition of {key}')
            name = f'_d{len(self.names)}'
            self.names[key] = name
            fields = [f.name for f in msgdef.fields]
            if any(keyword.iskeyword(f) for f in fields):   # not an attribute in the code
                raise Unsupported(f'a field of {key} is named like a Python keyword')
            self.classes[name] = type(msgdef.msg_name, (DecodedMessage,),
                                      {'__slots__': tuple(fields), '_type': key})
            self._emit(name, msgdef)
        return self.names[key]

    def _emit(self, name: str, msgdef) -> None:
        body: list[str] = [f'    m = _new(C{name})']
        run: list[tuple[str | None, str]] = []   # pending fixed fields: (attr or padding, code)
        # what is known of the offset here: (o - 4) % align == phase (align 1: nothing, as
        # where a message starts: it may be nested anywhere)
        known = {'align': 1, 'phase': 0}

        def consumed(n: int) -> None:
            known['phase'] = (known['phase'] + n) % known['align']

        def aligned(size: int) -> None:
            """Align the offset at run time (after a string or a sequence)."""
            body.append(f'    o += -(o - 4) % {size}')
            known['align'], known['phase'] = size, 0

        def flush() -> None:
            """Read the pending fixed fields with one struct call."""
            if not run:
                return
            fmt = '<' + ''.join(code for _, code in run)
            targets = ', '.join(f'm.{attr}' for attr, _ in run if attr is not None)
            body.append(f'    {targets}, = _unpack({fmt!r}, b, o); o += {struct.calcsize(fmt)}')
            run.clear()

        def fixed(attr: str, code: str, size: int) -> None:
            """A fixed-size field, its padding known here or aligned at run time."""
            if size > 1 and known['align'] < size:
                flush()
                aligned(size)
            pad = -known['phase'] % size
            if pad:
                run.append((None, f'{pad}x'))
                consumed(pad)
            run.append((attr, code))
            consumed(size)

        def unknown() -> None:
            known['align'], known['phase'] = 1, 0

        if not msgdef.fields:   # ROS 2 gives an empty message one uint8
            body.append('    o += 1')
            unknown()
        for field in msgdef.fields:
            t = field.type
            if t.is_primitive_type() and t.type not in PRIMITIVES and t.type != 'string':
                raise Unsupported(f'{t.type} in {msgdef.msg_name}')
            fixed_n = t.array_size if t.is_array and t.is_fixed_size_array() else None
            if t.type in PRIMITIVES and not t.is_array:
                fixed(field.name, *PRIMITIVES[t.type])
                continue
            flush()
            if t.type in PRIMITIVES:             # an array of numbers
                code, size = PRIMITIVES[t.type]
                count = self._count(body, fixed_n, aligned)
                if size > 1:   # as Fast CDR: an empty sequence is not padded
                    body.append(f'    o += -(o - 4) % {size} if {count} else 0')
                if t.type in ('byte', 'uint8'):
                    body.append(f'    m.{field.name} = b[o:o + {count}]; o += {count}')
                else:
                    body.append(f'    m.{field.name} = list(_unpack("<%d{code}" % {count}, b, '
                                f'o)); o += {size} * {count}')
            else:            # a string or a nested message: read by _string or its function
                read = '_string' if t.type == 'string' else self.function(
                    f'{t.pkg_name}/{t.type}')
                if t.is_array:
                    count = self._count(body, fixed_n, aligned)
                    body += [f'    m.{field.name} = []', f'    for _ in range({count}):',
                             f'        v, o = {read}(b, o); m.{field.name}.append(v)']
                else:
                    body.append(f'    m.{field.name}, o = {read}(b, o)')
            unknown()
        flush()
        body.append('    return m, o')
        self.lines += [f'def {name}(b, o):', *body, '']

    @staticmethod
    def _count(body: list[str], fixed_n, aligned) -> str:
        """The element count of an array: its fixed size, or a uint32 read here."""
        if fixed_n is not None:
            return str(fixed_n)
        aligned(4)
        body.append('    n, = _unpack("<I", b, o); o += 4')
        return 'n'


def _string(b, o: int):
    """A CDR string at offset ``o``: (text, offset after it); as mcap_ros2, a length of 0
    or 1 (serializers differ on the empty string's null byte) reads as ''."""
    o += -(o - 4) % 4
    n, = struct.unpack_from('<I', b, o)
    o += 4
    if n <= 1:
        return '', o + n
    return b[o:o + n - 1].decode('utf-8'), o + n


def compiled_decoder(schema_name: str, schema_text: str):
    """A function bytes -> decoded message for the ``ros2msg`` schema, or None when the
    schema holds a type this module does not decode (``mcap_ros2`` then decodes it)."""
    from mcap_ros2._dynamic import TimeDefinition, _for_each_msgdef
    msgdefs = {'builtin_interfaces/Time': TimeDefinition,
               'builtin_interfaces/Duration': TimeDefinition}

    def add(full_name, short_name, msgdef):
        msgdefs[full_name] = msgdefs[short_name] = msgdef
    _for_each_msgdef(schema_name, schema_text, add)
    source = _Source(msgdefs)
    try:
        top = source.function(schema_name)
    except Unsupported:
        return None
    namespace = {'_unpack': struct.unpack_from, '_string': _string, '_new': object.__new__,
                 **{f'C{name}': cls for name, cls in source.classes.items()}}
    exec(compile('\n'.join(source.lines), f'<cdr decoder {schema_name}>', 'exec'), namespace)
    decode = namespace[top]

    def decoder(data: bytes):
        if len(data) < 4 or data[1] != CDR_LE:
            raise Unsupported('not little-endian CDR')
        return decode(data, 4)[0]
    return decoder


def bag_decoder(schema, message_encoding: str):
    """bytes -> message for one MCAP schema: the compiled decoder, and ``mcap_ros2``'s
    (made when first needed) for what that does not handle."""
    fast = compiled_decoder(schema.name, schema.data.decode())
    slow = []

    def decode(data: bytes):
        if fast is not None:
            try:
                return fast(data)
            except Unsupported:
                pass
        if not slow:
            from mcap_ros2.decoder import DecoderFactory
            slow.append(DecoderFactory().decoder_for(message_encoding, schema))
        return slow[0](data)
    return decode


@contextlib.contextmanager
def collector_paused():
    """The cyclic garbage collector off while decoded messages pile up: they hold no
    cycles, and its passes over the growing heap took a third of the time (a 4-sequence
    pivot's bag: 10.5 s against 7.2 s with mcap_ros2's decoding)."""
    collecting = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()
