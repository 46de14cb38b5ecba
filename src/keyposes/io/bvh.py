"""BVH (Biovision Hierarchy) reading and writing.

The hierarchy is small and is parsed line by line, so every problem can be named with its
line. The motion block holds nearly all of the file and is parsed in bulk by
:func:`numpy.loadtxt` (a C parser with correctly rounded float64 conversion that reads only
ASCII decimal literals); only when that fails, or its result has the wrong shape or a
non-finite value, is the block scanned again line by line to find and name the first bad
line. No array is ever sized from the declared ``Frames:`` count, so a lying header cannot
make the reader allocate.

Reader and writer stay in one module because the writer is the reader's inverse and their
rules (channel spellings, number syntax) must change together; the motion block's parser (the
bulk path and the line-by-line scan that names a bad line) is :mod:`keyposes.io._bvh_motion`.

See ``docs/formats.md`` for the quirks handled and the errors raised, and
``docs/reliability.md`` for what the reader promises on hostile input and how that is tested.
"""

from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass

import numpy as np

from keyposes.errors import FormatError
from keyposes.io._bvh_motion import (
    ExtraMotionWarning,
    TruncatedMotionWarning,
    _last_line,
    _nth_data_line,
    _parse_motion,
)
from keyposes.io._bvh_write import format_bvh, write_bvh
from keyposes.io._limits import MAX_ANGLE_DEG, MAX_LENGTH_CM, first_past, first_too_long, frame_time_problem
from keyposes.io._text import (
    MAX_DEPTH,
    MAX_INT_DIGITS,
    MAX_JOINTS,
    line_of_offset,
    parse_float,
    parse_int,
    quote,
    read_regular_file,
)
from keyposes.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton

__all__ = ["read_bvh", "write_bvh", "format_bvh", "TruncatedMotionWarning", "ExtraMotionWarning"]


# Channel names are matched case-insensitively (some exporters write ``XPOSITION``) and
# stored in the spelling :mod:`keyposes.motion` uses, so code downstream compares names
# with ``==``.
_CHANNEL_NAMES = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}

_FRAMES = re.compile(r"Frames\s*:\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"Frame\s+Time\s*:\s*(\S*)\s*$", re.IGNORECASE)


def read_bvh(path, *, length_unit=None, allow_truncated: bool = False) -> Motion:
    """Read a BVH file into a :class:`~keyposes.motion.Motion`.

    Parameters
    ----------
    path : str or path-like
        The ``.bvh`` file (a regular file: a directory, named pipe or device is refused
        without being opened). Any line endings (LF, CRLF, CR, mixed), tabs or spaces,
        ``#`` comment lines (and ``#`` to the end of a motion line), any number of channels
        on any joint in any order.
    length_unit : str or float, optional
        Length unit of offsets and position channels: a name from
        :data:`keyposes.units.UNITS` or a number of centimetres per file unit. Detected
        from the rest-pose height (:func:`keyposes.units.detect_length_unit`) when omitted;
        ``meta["length_unit_detection"]`` then says how sure the detection is.
    allow_truncated : bool, default False
        When the file holds fewer motion lines than ``Frames:`` declares (a cut-off
        download, say), return the frames that are there, dropping a last line that was
        cut mid-way, and emit a :class:`TruncatedMotionWarning` instead of raising.

    Returns
    -------
    Motion
        ``values`` of shape (n_frames, n_channels), float64, exactly as in the file
        (degrees and file length units); ``format="bvh"``; ``reference_frame`` from
        :func:`keyposes.reference.detect_reference_frame`. The skeleton's
        ``additive_positions`` says how position channels on non-root joints are read
        (:func:`keyposes.reference.position_channel_reading`; ``meta["position_channels"]``
        gives the evidence).

    Raises
    ------
    FormatError
        For anything malformed, naming the file, the 1-based line and what was expected:
        numbers must be finite ASCII decimals, counts at most 18 digits, joints nested at
        most :data:`~keyposes.io._text.MAX_DEPTH` deep.

    Warns
    -----
    ExtraMotionWarning
        When the file holds more motion lines than ``Frames:`` declares: the declared frames
        are returned.
    """
    from keyposes.reference import detect_reference_frame, position_channel_reading
    from keyposes.units import resolve_length_unit_detail

    path = os.fspath(path)
    lines = _read_lines(path)
    skeleton, frames_declared, frame_time, data_start, offset_lines = _parse_header(lines, path)
    values = _parse_motion(
        lines, data_start, skeleton.n_channels, frames_declared, path, allow_truncated=allow_truncated
    )
    reading = position_channel_reading(skeleton, values)
    meta: dict = {"frames_declared": frames_declared}
    if reading is not None:
        skeleton = dataclasses.replace(skeleton, additive_positions=reading["additive"])
        meta["position_channels"] = {k: v for k, v in reading.items() if k != "additive"}
    detection = resolve_length_unit_detail(length_unit, skeleton=skeleton, path=path)
    _check_lengths(skeleton, values, detection.cm_per_unit, offset_lines, lines, data_start, path)
    meta["length_unit_detection"] = detection.as_dict()
    return Motion(
        values=values,
        frame_time=frame_time,
        skeleton=skeleton,
        source=path,
        format="bvh",
        length_unit=detection.name,
        cm_per_unit=detection.cm_per_unit,
        reference_frame=detect_reference_frame(values, skeleton),
        meta=meta,
    )


def _check_lengths(
    skeleton: Skeleton, values: np.ndarray, cm_per_unit: float, offset_lines, lines, data_start, path: str
) -> None:
    """Refuse an offset or position channel past :data:`~keyposes.io._limits.MAX_LENGTH_CM`, or a
    rotation channel past :data:`~keyposes.io._limits.MAX_ANGLE_DEG`, at its line.

    ``offset_lines`` is (line of each joint's OFFSET, line of each End Site's OFFSET).
    """
    joint_lines, site_lines = offset_lines

    def refuse(what: str, value: float, line: int) -> FormatError:
        return FormatError(
            f"{what} is {value:g} file units, {value * cm_per_unit:g} cm: more than "
            f"{MAX_LENGTH_CM:g} cm, beyond any capture (is the length unit right? "
            "--length-unit sets it)",
            path=path,
            line=line,
        )

    bad = first_too_long(skeleton.offsets, cm_per_unit)
    if bad is not None:
        j = bad[0]
        raise refuse(f"the OFFSET of {skeleton.names[j]}", float(skeleton.offsets[bad]), joint_lines[j])
    for k, (parent, offset) in enumerate(skeleton.end_sites):
        bad = first_too_long(offset, cm_per_unit)
        if bad is not None:
            raise refuse(f"the End Site OFFSET of {skeleton.names[parent]}", float(offset[bad]), site_lines[k])
    names = skeleton.column_names()
    columns = [i for i, name in enumerate(names) if name.rsplit(".", 1)[-1] in POSITION_CHANNELS]
    bad = first_too_long(values[:, columns], cm_per_unit)
    if bad is not None:
        row, col = bad
        raise refuse(
            f"position channel {names[columns[col]]} of motion line {row + 1}",
            float(values[row, columns[col]]),
            _nth_data_line(lines, data_start, row),
        )
    angles = [i for i, name in enumerate(names) if name.rsplit(".", 1)[-1] not in POSITION_CHANNELS]
    bad = first_past(values[:, angles], MAX_ANGLE_DEG)
    if bad is not None:
        row, col = bad
        raise FormatError(
            f"rotation channel {names[angles[col]]} of motion line {row + 1} is "
            f"{values[row, angles[col]]:g} degrees: more than {MAX_ANGLE_DEG:g}, past what can be "
            "unwrapped and measured",
            path=path,
            line=_nth_data_line(lines, data_start, row),
        )


def _read_lines(path: str) -> list[str]:
    """The file's lines, line endings removed; ``lines[i]`` is file line ``i + 1``."""
    raw = read_regular_file(path, "a BVH file")
    if raw.isspace() or not raw:
        raise FormatError("file is empty, expected 'HIERARCHY'", path=path, line=1)
    nul = raw.find(b"\0")
    if nul >= 0:
        raise FormatError(
            f"NUL byte at byte offset {nul}: this is a binary file, expected BVH text",
            path=path,
            line=line_of_offset(raw, nul),
        )
    try:
        # Nearly every BVH file is ASCII, which decodes several times faster than UTF-8.
        text = raw.decode("ascii") if raw.isascii() else raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(
            f"byte 0x{raw[exc.start]:02x} at byte offset {exc.start} is not UTF-8 text, expected BVH text",
            path=path,
            line=line_of_offset(raw, exc.start),
        ) from None
    if "\r" in text:
        # Normalise first so that header and motion lines are numbered the way an editor
        # numbers them, whatever mix of CRLF, LF and CR the converter left.
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text.split("\n")


class _Tokens:
    """Whitespace tokens of the header with their 1-based line numbers."""

    def __init__(self, lines: list[str], path: str):
        self.lines = lines
        self.path = path
        self.i = 0  # index of the next line to tokenise
        # The current line's tokens, reversed: pop() from the end is O(1) where pop(0) would
        # make a hostile line of a million tokens quadratic.
        self.buf: list[str] = []
        self.line = 0  # line number of the tokens in buf

    def _fill(self) -> bool:
        while not self.buf:
            if self.i >= len(self.lines):
                return False
            text = self.lines[self.i]
            self.i += 1
            stripped = text.strip()
            if not stripped or stripped.startswith("#"):
                continue
            self.buf = stripped.split()[::-1]
            self.line = self.i
        return True

    def next(self, expected: str) -> str:
        if not self._fill():
            raise FormatError(f"file ends, expected {expected}", path=self.path, line=_last_line(self.lines))
        return self.buf.pop()

    def rest_of_line(self) -> list[str]:
        """The tokens left on the current line (a joint name may contain spaces)."""
        rest, self.buf = self.buf[::-1], []
        return rest

    def error(self, message: str) -> FormatError:
        return FormatError(message, path=self.path, line=self.line)

    def number(self, what: str) -> float:
        tok = self.next(what)
        x = parse_float(tok)
        if x is None:
            raise self.error(f"expected {what} (a finite decimal number), found {quote(tok)}")
        return x


@dataclass
class _Open:
    """A joint whose '}' has not been read yet."""

    index: int
    keyword: str
    name: str
    line: int
    seen_offset: bool = False
    seen_channels: bool = False


def _parse_header(lines: list[str], path: str):
    """Parse HIERARCHY and the MOTION header.

    Returns (skeleton, n_frames, frame_time, data_start, (line of each joint's OFFSET, line
    of each End Site's OFFSET)).

    The hierarchy is parsed with an explicit stack of open joints, not by recursion, so the
    nesting depth is bounded by :data:`~keyposes.io._text.MAX_DEPTH` with a FormatError,
    never by Python's recursion limit.
    """
    tok = _Tokens(lines, path)
    first = tok.next("'HIERARCHY'")
    if first.upper() != "HIERARCHY":
        raise tok.error(f"expected 'HIERARCHY' as the first word, found {quote(first)}")

    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    offset_lines: list[int] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[tuple[int, np.ndarray]] = []
    site_lines: list[int] = []
    stack: list[_Open] = []

    def parse_offset() -> tuple[float, float, float]:
        return (tok.number("an OFFSET x"), tok.number("an OFFSET y"), tok.number("an OFFSET z"))

    def open_joint(parent: int, keyword: str, keyword_line: int) -> None:
        if len(stack) > MAX_DEPTH:
            raise FormatError(
                f"{keyword} nested {len(stack)} levels deep; at most {MAX_DEPTH} are read "
                "(no skeleton is that deep: the braces are probably wrong)",
                path=path,
                line=keyword_line,
            )
        if len(names) >= MAX_JOINTS:
            raise FormatError(
                f"more than {MAX_JOINTS} joints; at most {MAX_JOINTS} are read "
                "(real skeletons have a few hundred at most)",
                path=path,
                line=keyword_line,
            )
        # The name is the rest of the line (names with spaces exist); '{' may end it.
        words = tok.rest_of_line()
        brace_on_line = bool(words) and words[-1] == "{"
        if brace_on_line:
            words = words[:-1]
        if not words:
            raise FormatError(f"expected a joint name after {keyword}", path=path, line=keyword_line)
        name = " ".join(words)
        if not brace_on_line:
            opening = tok.next(f"'{{' opening {keyword} {name}")
            if opening != "{":
                raise tok.error(f"expected '{{' opening {keyword} {name}, found {quote(opening)}")
        stack.append(_Open(len(names), keyword, name, keyword_line))
        names.append(name)
        parents.append(parent)
        offsets.append((0.0, 0.0, 0.0))
        offset_lines.append(keyword_line)
        channels.append(())

    def parse_end_site(parent: int) -> None:
        line = tok.line
        site = tok.next("'Site' after 'End'")
        if site.upper() != "SITE":
            raise tok.error(f"expected 'End Site', found 'End {quote(site)}'")
        opening = tok.next("'{' opening End Site")
        if opening != "{":
            raise tok.error(f"expected '{{' opening End Site, found {quote(opening)}")
        word = tok.next("OFFSET in End Site")
        if word.upper() != "OFFSET":
            raise tok.error(f"expected OFFSET in End Site (line {line}), found {quote(word)}")
        site_lines.append(tok.line)
        offset = np.array(parse_offset())
        closing = tok.next(f"'}}' closing End Site (opened at line {line})")
        if closing != "}":
            raise tok.error(f"expected '}}' closing End Site (opened at line {line}), found {quote(closing)}")
        end_sites.append((parent, offset))

    while True:
        if not stack:
            word = tok.next("ROOT or MOTION")
            upper = word.upper()
            if upper == "ROOT":
                open_joint(-1, "ROOT", tok.line)
                continue
            if upper == "MOTION":
                break
            if word == "}":
                raise tok.error("unexpected '}': no joint is open here (unbalanced braces)")
            raise tok.error(f"expected ROOT or MOTION, found {quote(word)}")
        top = stack[-1]
        word = tok.next(f"'}}' closing {top.keyword} {top.name} (opened at line {top.line})")
        upper = word.upper()
        if word == "}":
            if not top.seen_offset:
                raise FormatError(f"{top.keyword} {top.name} has no OFFSET", path=path, line=top.line)
            stack.pop()
        elif upper == "OFFSET":
            if top.seen_offset:
                raise tok.error(f"second OFFSET in {top.name}")
            offset_lines[top.index] = tok.line
            offsets[top.index] = parse_offset()
            top.seen_offset = True
        elif upper == "CHANNELS":
            if top.seen_channels:
                raise tok.error(f"second CHANNELS line in {top.name}")
            channels[top.index] = _parse_channels(tok, top.name)
            top.seen_channels = True
        elif upper == "JOINT":
            open_joint(top.index, "JOINT", tok.line)
        elif upper == "END":
            parse_end_site(top.index)
        elif upper in ("MOTION", "ROOT"):
            raise tok.error(f"expected '}}' closing {top.keyword} {top.name} (opened at line {top.line}), found {word}")
        else:
            raise tok.error(f"expected OFFSET, CHANNELS, JOINT, End Site or '}}' in {top.name}, found {quote(word)}")
    if not names:
        raise tok.error("MOTION before any ROOT: the hierarchy has no joints")
    motion_line = tok.line
    if tok.rest_of_line():
        raise tok.error("expected nothing after MOTION on its line")

    frames: int | None = None
    frame_time: float | None = None
    while frames is None or frame_time is None:
        # Header lines are matched whole: "Frames:\t802", "Frame Time: .0083333".
        if not tok._fill():
            missing = "a 'Frames:' line" if frames is None else "a 'Frame Time:' line"
            raise FormatError(
                f"file ends, expected {missing} after MOTION (line {motion_line})", path=path, line=_last_line(lines)
            )
        text = " ".join(tok.rest_of_line())
        line = tok.line
        if (m := _FRAMES.fullmatch(text)) and frames is None:
            frames = parse_int(m.group(1))
            if frames is None:
                raise FormatError(
                    f"expected a whole number of frames >= 0 (ASCII digits, at most "
                    f"{MAX_INT_DIGITS}), found {quote(m.group(1))}",
                    path=path,
                    line=line,
                )
        elif (m := _FRAME_TIME.fullmatch(text)) and frame_time is None:
            value = m.group(1)
            frame_time = parse_float(value)
            if frame_time is None:
                raise FormatError(
                    f"expected a frame time in seconds (a finite decimal number), found {quote(value)}",
                    path=path,
                    line=line,
                )
            if not frame_time > 0:
                raise FormatError(
                    f"frame time must be a positive number of seconds, found {value}", path=path, line=line
                )
            if (problem := frame_time_problem(frame_time)) is not None:
                raise FormatError(problem, path=path, line=line)
        else:
            missing = "'Frames: <count>'" if frames is None else "'Frame Time: <seconds>'"
            raise FormatError(f"expected {missing} after MOTION, found {quote(text)}", path=path, line=line)
    skeleton = Skeleton(
        names=tuple(names),
        parents=np.array(parents, dtype=np.int64),
        offsets=np.array(offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(channels),
        end_sites=tuple(end_sites),
    )
    if skeleton.n_channels == 0:
        raise FormatError(
            "the hierarchy declares no CHANNELS, so there is no motion to read", path=path, line=motion_line
        )
    return skeleton, frames, frame_time, tok.i, (offset_lines, site_lines)


def _parse_channels(tok: _Tokens, joint: str) -> tuple[str, ...]:
    line = tok.line
    count_text = tok.next("a channel count")
    count = parse_int(count_text)
    if count is None:
        raise tok.error(f"expected a channel count (ASCII digits) after CHANNELS, found {quote(count_text)}")
    # The names must be on the CHANNELS line: reading on past it would swallow the next
    # keyword and report a confusing error far from the real one.
    words = tok.rest_of_line()
    if len(words) != count:
        raise FormatError(
            f"CHANNELS declares {count} channels for {joint} but names {len(words)}: {quote(' '.join(words))}",
            path=tok.path,
            line=line,
        )
    out = []
    for word in words:
        name = _CHANNEL_NAMES.get(word.lower())
        if name is None:
            raise FormatError(
                f"unknown channel {quote(word)} in {joint}; expected one of "
                + ", ".join(POSITION_CHANNELS + ROTATION_CHANNELS),
                path=tok.path,
                line=line,
            )
        if name in out:
            raise FormatError(f"channel {name} appears twice in {joint}", path=tok.path, line=line)
        out.append(name)
    return tuple(out)
