"""Structure-aware fuzz cases for the readers: files generated from each format's grammar.

The mutation fuzzer (``fuzz_readers.py``) changes bytes of real files, so most of its cases
die at the first damaged token. These generators instead write a file field by field, as
a writer would, and at every field make a hostile choice with a small probability: a
keyword misspelt or missing, a name empty or huge, a count that lies, a number that is
NaN, infinite, subnormal, 1e308, of 5000 digits or not ASCII, a brace missing or doubled.
Most of the file stays well-formed, so a hostile value reaches the code after the parser
(unit detection, kinematics, the consistency checks) as often as the parser itself.

- BVH: hierarchy (joints, offsets, channels, End Sites, nesting; now and then thousands of
  sibling joints, past :data:`keyposes.io._text.MAX_JOINTS`), the MOTION header, the
  frames.
- ASF/AMC: units, root, bones (direction, length, axis, dof, limits), hierarchy; the AMC
  frames that go with it.
- C3D: a small writer (512-byte header, group and parameter records, frames; Intel, DEC
  and MIPS layouts; float and scaled int16 storage) where every numeric parameter
  (``POINT:USED``, ``SCALE``, ``RATE``, ``FRAMES``, ``DATA_START``, ``LONG_FRAMES``,
  ``ANALOG:USED``, ``RATE``) may be re-typed (int16, real, byte, char) and set to NaN,
  +-inf, -1, 0, 1e30, 65535, a fraction, and the pointers (parameter block, data start,
  record links) may point before the header, into it, or past the end.

Every generator is a pure function of a :class:`random.Random`, so a case is reproduced
from (seed, format, index) like the mutation cases.
"""

from __future__ import annotations

import math
import random
import struct

import numpy as np

__all__ = ["GENERATORS", "asfamc_case", "bvh_case", "c3d_case", "c3d_file", "c3d_seeds"]

#: Number tokens a text reader must refuse or survive.
HOSTILE_NUMBERS = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e309",
    "-1e309",
    "1e308",
    "-1e308",
    "1e-320",
    "4e-324",
    "1e-400",
    "1e300",
    "1e30",
    "1e12",
    "-1",
    "0",
    "-0",
    "65535",
    "65536",
    "4294967297",
    "1" * 19,
    "9" * 5000,
    "9_3",
    "٣",
    "１２",
    "0x1A",
    "1,5",
    "--1",
    "+",
    ".",
    "e5",
    "1e",
    "",
    "\u00a0",
    "2.5",
]
HOSTILE_NAMES = ["", "{", "}", "é" * 3, "x" * 5000, "a b", "\t", "#", "ROOT", "End", "\ufeff", "MOTION"]
ROTATIONS = ["Xrotation", "Yrotation", "Zrotation"]
POSITIONS = ["Xposition", "Yposition", "Zposition"]


class _Choices:
    """Draws for one case: the well-formed value, or with probability ``p`` a hostile one."""

    def __init__(self, rng: random.Random):
        self.rng = rng
        # Some cases are nearly clean, some hostile everywhere.
        self.p = rng.choice([0.0, 0.01, 0.03, 0.08, 0.2])

    def hostile(self) -> bool:
        return self.rng.random() < self.p

    def number(self, good: float | str) -> str:
        if self.hostile():
            return self.rng.choice(HOSTILE_NUMBERS)
        return good if isinstance(good, str) else repr(float(good))

    def count(self, good: int) -> str:
        if self.hostile():
            return self.rng.choice([str(good + 1), str(max(0, good - 1)), "-1", "0", "1e3", "٣", "9" * 30, "", "x"])
        return str(good)

    def word(self, good: str, *bad: str) -> str:
        if self.hostile():
            return self.rng.choice([good.lower(), good.upper(), good[:-1], "", *bad, *HOSTILE_NAMES])
        return good


# --- BVH ----------------------------------------------------------------------------------------


def bvh_case(rng: random.Random) -> dict[str, bytes]:
    """One BVH file from the grammar, hostile at random fields."""
    c = _Choices(rng)
    out: list[str] = [c.word("HIERARCHY")]
    n_channels = 0
    many = rng.random() < 0.01  # now and then a wide skeleton, at or past the joint limit
    n_joints = rng.choice([10_001, 10_000, 3000]) if many else rng.choice([1, 2, 3, 5, 8, 20])
    depth_of: list[int] = []
    open_depth = 0
    for j in range(n_joints):
        if j > 0:
            # close some of the open joints, so that the next is a child of any ancestor
            close = 0 if many else rng.randint(0, max(0, open_depth - 1))
            if many:
                close = 1 if open_depth > 1 else 0
            out += [c.word("}", "{", "") for _ in range(close)]
            open_depth -= close
        pad = "  " * open_depth
        keyword = "ROOT" if j == 0 else "JOINT"
        name = c.word(f"j{j}") if not many else f"j{j}"
        brace_same_line = rng.random() < 0.2
        out.append(f"{pad}{c.word(keyword, 'JOIN', 'End')} {name}" + (" {" if brace_same_line else ""))
        if not brace_same_line:
            out.append(pad + c.word("{", "{{", "}"))
        open_depth += 1
        depth_of.append(open_depth)
        offset = [c.number(rng.choice([0, 1.5, -3.25, 10, rng.uniform(-50, 50)])) for _ in range(3)]
        if c.hostile():
            offset = offset[: rng.randint(0, 4)] + ([c.number(1)] if rng.random() < 0.5 else [])
        out.append(f"{pad}  {c.word('OFFSET', 'OFSET')} " + " ".join(offset))
        if j == 0:
            chans = POSITIONS + rng.sample(ROTATIONS, 3)
        else:
            chans = rng.sample(ROTATIONS, rng.randint(0, 3))
            if rng.random() < 0.2:
                chans = rng.sample(POSITIONS, rng.randint(1, 3)) + chans
        if c.hostile():
            chans = chans + [rng.choice(["Wrotation", chans[0] if chans else "Xrotation", "xROTATION", "٣"])]
        declared = c.count(len(chans))
        out.append(f"{pad}  {c.word('CHANNELS')} {declared} " + " ".join(chans))
        n_channels += len(chans)
        if rng.random() < 0.4 and not many:
            out += [
                f"{pad}  {c.word('End')} {c.word('Site')}",
                pad + "  " + c.word("{"),
                f"{pad}    OFFSET " + " ".join(c.number(rng.uniform(-5, 5)) for _ in range(3)),
                pad + "  " + c.word("}"),
            ]
        if c.hostile():  # a stray keyword or brace anywhere in the hierarchy
            out.append(pad + rng.choice(["}", "{", "MOTION", "ROOT x", "OFFSET 0 0 0", "CHANNELS 1 Xrotation"]))
    out += [c.word("}") for _ in range(open_depth)]
    n_frames = rng.choice([0, 1, 2, 5, 12])
    out.append(c.word("MOTION"))
    out.append(f"{c.word('Frames:', 'Frames', 'Frame:')} {c.count(n_frames)}")
    frame_time = rng.choice(["0.0083333", "0.033333", "1", "1e-6", "3600"])
    out.append(f"{c.word('Frame Time:', 'FrameTime:', 'Frame Time')} {c.number(frame_time)}")
    for _ in range(n_frames):
        row = [c.number(rng.choice([0.0, rng.uniform(-180, 180), rng.uniform(-1e3, 1e3)])) for _ in range(n_channels)]
        if c.hostile():
            row = row[: rng.randint(0, len(row))] if rng.random() < 0.5 else row + ["0"]
        out.append(" ".join(row))
    if c.hostile():
        out.append(rng.choice(["1 2 3", "#", "", "\x00", "MOTION"]))
    eol = rng.choice(["\n", "\n", "\r\n", "\r"])
    return {".bvh": (eol.join(out) + eol).encode("utf-8", "surrogatepass")}


# --- ASF/AMC ------------------------------------------------------------------------------------


def asfamc_case(rng: random.Random) -> dict[str, bytes]:
    """An ASF skeleton and an AMC motion from their grammar, hostile at random fields."""
    c = _Choices(rng)
    many = rng.random() < 0.01
    n_bones = rng.choice([10_001, 3000]) if many else rng.choice([1, 2, 3, 6, 12])
    asf = [":version 1.10", ":name fuzz", c.word(":units")]
    asf += [
        f"  mass {c.number(1.0)}",
        f"  length {c.number(rng.choice(['0.45', '1', '2.54', '0.01']))}",
        f"  angle {c.word(rng.choice(['deg', 'rad']), 'grad', 'degrees')}",
    ]
    root_order = ["TX", "TY", "TZ", "RX", "RY", "RZ"]
    if c.hostile():
        root_order = root_order[: rng.randint(0, 6)] + [rng.choice(["TW", "rx", "RX"])]
    asf += [
        c.word(":root"),
        "   order " + " ".join(root_order),
        f"   axis {c.word('XYZ', 'XYW', 'XXY')}",
        "   position " + " ".join(c.number(0) for _ in range(3)),
        "   orientation " + " ".join(c.number(0) for _ in range(3)),
        c.word(":bonedata"),
    ]
    dofs: dict[str, list[str]] = {}
    for b in range(n_bones):
        name = f"b{b}" if many else c.word(f"b{b}")
        dof = [] if many else rng.sample(["rx", "ry", "rz"], rng.randint(0, 3))
        if c.hostile():
            dof = dof + [rng.choice(["tx", "rw", dof[0] if dof else "rx"])]
        dofs[name] = dof
        direction = [c.number(rng.uniform(-1, 1)) for _ in range(3)]
        asf += [
            c.word("  begin"),
            f"     id {b + 1}",
            f"     name {name}",
            "     direction " + " ".join(direction if not c.hostile() else direction[:2]),
            f"     length {c.number(rng.choice([0.5, 1, 3.2, 7]))}",
            "     axis " + " ".join(c.number(rng.choice([0, 90, -45])) for _ in range(3)) + " " + c.word("XYZ"),
        ]
        if dof:
            asf.append("    dof " + " ".join(dof))
            asf.append("    limits " + "\n           ".join(f"({c.number(-180)} {c.number(180)})" for _ in dof))
        asf.append(c.word("  end"))
    asf += [c.word(":hierarchy"), "  begin"]
    names = list(dofs)
    if many:
        asf += [f"    root {' '.join(names[:1])}"] + [f"    {names[i - 1]} {names[i]}" for i in range(1, len(names))]
    else:
        parents = {n: rng.choice(["root"] + names[:i]) for i, n in enumerate(names)}
        if c.hostile():
            victim = rng.choice(names)
            parents[victim] = rng.choice([victim, "nobody", names[-1]])  # a loop, an unknown, a later bone
        children: dict[str, list[str]] = {}
        for n, p in parents.items():
            children.setdefault(p, []).append(n)
        asf += [f"    {p} {' '.join(cs)}" for p, cs in children.items()]
    asf.append(c.word("  end"))
    amc = [":FULLY-SPECIFIED", c.word(rng.choice([":DEGREES", ":RADIANS"]))]
    first = rng.choice([0, 1, 1, 7])
    for f in range(rng.choice([0, 1, 2, 5])):
        amc.append(c.count(first + f))
        amc.append("root " + " ".join(c.number(rng.uniform(-100, 100)) for _ in root_order))
        for n, dof in dofs.items():
            if dof and not c.hostile():
                amc.append(f"{n} " + " ".join(c.number(rng.uniform(-90, 90)) for _ in dof))
        if c.hostile():
            amc.append(rng.choice(["nobody 1 2 3", f"{names[0]} 1 2 3 4 5", "root 1"]))
    return {
        ".asf": ("\n".join(asf) + "\n").encode("utf-8", "surrogatepass"),
        ".amc": ("\n".join(amc) + "\n").encode("utf-8", "surrogatepass"),
    }


# --- C3D ----------------------------------------------------------------------------------------

PROCESSORS = {"intel": 84, "dec": 85, "mips": 86}
_SNAN = "snan"
HOSTILE_REALS = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e30, 65535.0, 2.5, -0.5, 1e-30, 3e38, _SNAN]
HOSTILE_INTS = [-1, 0, 65535, 32767, -32768, 1, 255]


def _reals(values, processor: str) -> bytes:
    """float32 values in a processor's layout; DEC as VAX F-floats (non-finite: the reserved operand)."""
    out = bytearray()
    for v in values:
        if v == _SNAN:
            bits = 0x7FA00000
        else:
            with np.errstate(over="ignore"):
                bits = int(np.array([v], dtype=np.float32).view("<u4")[0])
        if processor == "intel":
            out += struct.pack("<I", bits)
        elif processor == "mips":
            out += struct.pack(">I", bits)
        else:
            exponent = (bits >> 23) & 0xFF
            if exponent == 0xFF or v == _SNAN:
                vax = 0x80000000  # the reserved operand: sign set, exponent 0
            elif exponent == 0 or exponent > 253:
                vax = 0 if exponent == 0 else bits  # no VAX twin: zero, or the raw bits
            else:
                vax = bits + (2 << 23)
            out += struct.pack("<HH", vax >> 16, vax & 0xFFFF)
    return bytes(out)


def _int16(values, processor: str) -> bytes:
    e = ">" if processor == "mips" else "<"
    return b"".join(struct.pack(e + "h", int(v)) for v in values)


def _record(name: bytes, gid: int, body: bytes, processor: str, link: int | None = None) -> bytes:
    tail = body + b"\x00"  # an empty description
    e = ">" if processor == "mips" else "<"
    link = len(tail) + 2 if link is None else link
    return bytes([len(name) & 0xFF, gid & 0xFF]) + name + struct.pack(e + "h", link) + tail


def _numeric(value, ptype: int, processor: str) -> bytes:
    """A one-value parameter body of type ``ptype`` (-1 char, 1 byte, 2 int16, 4 real)."""
    if ptype == 4:
        return bytes([4, 0]) + _reals([value], processor)
    if ptype == 2:
        v = 0 if value == _SNAN or not math.isfinite(value) else int(max(-32768, min(65535, value)))
        return bytes([2, 0]) + _int16([v - 65536 if v > 32767 else v], processor)
    if ptype == 1:
        v = 0 if value == _SNAN or not math.isfinite(value) else int(value) & 0xFF
        return bytes([1, 0, v])
    text = str(value).encode()[:8]
    return bytes([0xFF, 1, len(text)]) + text


def c3d_file(rng: random.Random, c: _Choices | None = None) -> bytes:
    """A C3D file: well-formed when ``c`` never chooses hostile, else hostile at random fields."""
    c = c if c is not None else _Choices(rng)
    processor = rng.choice(list(PROCESSORS))
    storage = rng.choice(["float", "int"])
    n_points = rng.choice([1, 2, 3, 5])
    n_frames = rng.choice([1, 2, 4, 9])
    analog = rng.choice([0, 0, 1, 3])
    rate = rng.choice([30.0, 100.0, 120.0, 240.0])
    scale = rng.choice([0.1, 0.01, 1.0])
    stored_scale = -scale if storage == "float" else scale

    def real_or_hostile(good):
        return rng.choice(HOSTILE_REALS) if c.hostile() else good

    def typed(good):
        """(type, value): the count as int16 usually, re-typed and hostile now and then."""
        if not c.hostile():
            return (rng.choice([2, 2, 4]), good)
        return (rng.choice([-1, 1, 2, 4, 4, 4]), rng.choice(HOSTILE_REALS + HOSTILE_INTS))

    numbers = {
        ("POINT", "USED"): typed(n_points),
        ("POINT", "FRAMES"): typed(n_frames),
        ("POINT", "SCALE"): (4, real_or_hostile(stored_scale)),
        ("POINT", "RATE"): (4, real_or_hostile(rate)),
        ("ANALOG", "USED"): typed(1 if analog else 0),
        ("ANALOG", "RATE"): (4, real_or_hostile(rate * analog)),
    }
    if rng.random() < 0.3:
        numbers[("POINT", "DATA_START")] = typed(0)  # filled in below
    if rng.random() < 0.2:
        numbers[("POINT", "LONG_FRAMES")] = (4, real_or_hostile(float(n_frames)))
    labels = [rng.choice(["A", "B", "LASI", f"M{i}", ""]) for i in range(n_points)]
    if c.hostile():
        labels = [rng.choice(["A", "é", "x" * 40, "\x00\x01"])] * rng.choice([n_points, 300, 4000])

    def section(data_start: int) -> bytes:
        records = _record(b"POINT", -1, b"", processor) + _record(b"ANALOG", -2, b"", processor)
        for (group, name), (ptype, value) in numbers.items():
            if name == "DATA_START" and ptype != -1 and value == 0:
                value = data_start
            gid = 1 if group == "POINT" else 2
            link = rng.choice([0, -8, 30000, 3]) if c.hostile() else None
            records += _record(name.encode(), gid, _numeric(value, ptype, processor), processor, link)
        width = max(1, max(len(lab.encode("latin-1", "replace")) for lab in labels))
        raw = b"".join(lab.encode("latin-1", "replace").ljust(width) for lab in labels)
        dims = bytes([width & 0xFF, len(labels) & 0xFF]) if len(labels) < 256 else bytes([width & 0xFF, 255])
        raw = raw[: dims[0] * dims[1]]
        records += _record(b"LABELS", 1, bytes([0xFF, 2]) + dims + raw, processor)
        units = rng.choice([b"mm", b"m", b"cm", b"mete", b"furlong"])
        records += _record(b"UNITS", 1, bytes([0xFF, 1, len(units)]) + units, processor)
        if c.hostile():  # a record with huge declared dimensions, or an unknown type
            records += _record(b"JUNK", 1, bytes([rng.choice([3, 4, 2]), 3, 255, 255, 255]), processor)
        records += b"\x00\x00"
        n_blocks = (4 + len(records) + 511) // 512
        return (bytes([1, 0x50, n_blocks, PROCESSORS[processor]]) + records).ljust(n_blocks * 512, b"\x00")

    body = section(3)
    data_start = 2 + len(body) // 512
    if ("POINT", "DATA_START") in numbers:
        body = section(data_start)
    header = bytearray(512)
    header[0] = rng.choice([0, 1, 3, 255]) if c.hostile() else 2
    header[1] = 0x50 if not c.hostile() else rng.choice([0x50, 0x51])
    e = ">" if processor == "mips" else "<"
    last = n_frames if not c.hostile() else rng.choice([0, 65535, n_frames + 1])
    header[2:10] = struct.pack(e + "4H", n_points if not c.hostile() else rng.choice([0, 65535]), analog, 1, last)
    header[12:16] = _reals([real_or_hostile(stored_scale)], processor)
    start_word = data_start if not c.hostile() else rng.choice([0, 1, 2, 65535, data_start + 1])
    if ("POINT", "DATA_START") in numbers and rng.random() < 0.7:
        start_word = 0  # the parameter is the one read
    header[16:20] = struct.pack(e + "2H", start_word, max(analog, 1) if analog else 0)
    header[20:24] = _reals([real_or_hostile(rate)], processor)

    rows = []
    for _f in range(n_frames):
        for _p in range(n_points):
            xyz = [rng.uniform(-2000, 2000) for _ in range(3)]
            if c.hostile():
                xyz[rng.randrange(3)] = rng.choice([math.nan, math.inf, 3e38, -3e38, 1e20, _SNAN, 0.0])
            residual = -1.0 if rng.random() < 0.1 else rng.choice([0.0, 1.0])
            rows.append(xyz + [residual])
        rows.append([0.0] * analog)
    flat = [v for row in rows for v in row]
    if storage == "float":
        frames = _reals(flat, processor)
    else:
        counts = []
        for v in flat:
            if v == _SNAN or not math.isfinite(v):
                counts.append(-32768)
            else:
                counts.append(int(max(-32768, min(32767, round(v / scale)))))
        frames = _int16(counts, processor)
    data = bytes(header) + body + frames
    if c.hostile():
        cut = rng.choice([len(data) - 1, len(data) - 7, 512 + 3, 600, len(data) + 0])
        data = data[:cut] if rng.random() < 0.7 else data + bytes(rng.randrange(256) for _ in range(13))
    return data


def c3d_case(rng: random.Random) -> dict[str, bytes]:
    """One C3D file from the small writer, hostile at random fields."""
    return {".c3d": c3d_file(rng, _Choices(rng))}


def c3d_seeds(n: int = 6) -> list[bytes]:
    """Well-formed C3D files of every layout and storage, for the mutation fuzzer's seeds."""
    out = []
    for k in range(n):
        rng = random.Random(f"c3d-seed:{k}")
        clean = _Choices(rng)
        clean.p = 0.0
        out.append(c3d_file(rng, clean))
    return out


GENERATORS = {"bvh": bvh_case, "asfamc": asfamc_case, "c3d": c3d_case}
