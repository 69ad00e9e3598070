"""Writing and reading cambio recordings (MCAP, with the ``mcap`` package).

:class:`BagWriter` stores each received message twice: its frames on the lossless channel
(:mod:`cambio.bag.lossless`) and its viewable form (:mod:`cambio.bag.view`). Chunks are
compressed (lz4 by default) and each finished chunk goes to the operating system at once, so
a recorder that is killed, or that runs out of disk, leaves a file readable up to its last
complete chunk; such a file has no summary, and :func:`read_info` says it is incomplete.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fnmatch
import os
from collections.abc import Iterable, Iterator
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.writer import CompressionType, Writer

from cambio.messages import MessageError
from cambio.messages.wire import decode, topic_frame

from .lossless import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    BagError,
    body_info,
    channel_topic,
    pack_frames,
    schema_description,
    source_topic,
    unpack_frames,
)
from .view import ViewConverter

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
DEFAULT_CHUNK_BYTES = 1 << 20
PROFILE = "cambio"


class _WriteThrough:
    """A file the MCAP writer writes records to without buffering: each finished chunk is in
    the operating system's hands (and survives the process) as soon as it is written."""

    def __init__(self, path: str):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._offset = 0

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while done < view.nbytes:
            done += os.write(self._fd, view[done:])
        self._offset += done
        return done

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclasses.dataclass
class WriteStats:
    messages: int = 0
    bytes_in: int = 0
    undecodable: int = 0


class BagWriter:
    """An MCAP recording being written; ``view`` None records the lossless channels only.

    ``write(topic, frames, log_time_ns)`` takes a message's frames after the topic one."""

    def __init__(self, path: str, *, compression: str = "lz4",
                 chunk_size: int = DEFAULT_CHUNK_BYTES, view: ViewConverter | None = None):
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r} (expected one of "
                           f"{sorted(COMPRESSIONS)})")
        if chunk_size < 1024:
            raise BagError(f"chunk size must be at least 1024 bytes, got {chunk_size}")
        try:
            self._file = _WriteThrough(path)
        except OSError as exc:
            raise BagError(f"cannot write {path}: {exc.strerror}") from None
        self.path = path
        # _WriteThrough has the file methods mcap's writer uses (write, tell, flush)
        self._mcap = Writer(self._file, chunk_size=chunk_size,  # type: ignore[arg-type]
                            compression=COMPRESSIONS[compression])
        self._mcap.start(profile=PROFILE, library="cambio")
        self._schemas: dict[tuple[str, str], int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self.view = view
        self.stats = WriteStats()
        self._closed = False

    def write(self, topic: str, frames: list[Any], log_time_ns: int) -> int:
        """Record one message received on ``topic`` at ``log_time_ns`` (ns since the epoch);
        returns its header's seq. A body that is not a cambio message raises MessageError
        (nothing is written); a write error raises OSError."""
        type_name, version, stamp, seq = body_info(_bytes(frames[0]))
        publish_ns = int(stamp * 1e9) if 0 < stamp < 1e11 else log_time_ns
        channel = self._channel(channel_topic(topic), type_name, SCHEMA_ENCODING,
                                lambda: schema_description(type_name, version),
                                MESSAGE_ENCODING,
                                {"topic": topic, "type": type_name, "version": str(version)},
                                key=f"{type_name}@{version}")
        data = pack_frames(frames)
        self._mcap.add_message(channel, log_time_ns, data, publish_ns, seq & 0xFFFFFFFF)
        self.stats.messages += 1
        self.stats.bytes_in += len(data)
        if self.view is not None:
            self._write_view(self.view, topic, frames, log_time_ns, publish_ns, seq)
        return seq

    def _write_view(self, view: ViewConverter, topic: str, frames: list[Any], log_ns: int,
                    publish_ns: int, seq: int) -> None:
        try:
            _, msg = decode([topic_frame(topic), *frames], topic=topic)
        except MessageError:  # a type this version does not know: kept losslessly only
            self.stats.undecodable += 1
            return
        for v in view.convert(topic, msg):
            channel = self._channel(v.topic, v.schema_name, v.schema_encoding,
                                    lambda v=v: v.schema_data, v.message_encoding,
                                    {"source": topic}, key=v.schema_name)
            self._mcap.add_message(channel, log_ns, v.data, publish_ns, seq & 0xFFFFFFFF)

    def _channel(self, topic: str, schema_name: str, schema_encoding: str, schema_data: Any,
                 message_encoding: str, metadata: dict[str, str], key: str) -> int:
        found = self._channels.get((topic, key))
        if found is not None:
            return found
        schema = self._schemas.get((schema_name, key))
        if schema is None:
            schema = self._mcap.register_schema(schema_name, schema_encoding, schema_data())
            self._schemas[(schema_name, key)] = schema
        channel = self._mcap.register_channel(topic, message_encoding, schema, metadata)
        self._channels[(topic, key)] = channel
        return channel

    def close(self) -> None:
        """Write the last chunk and the summary (index, statistics). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._mcap.finish()
        finally:
            self._file.close()

    def abandon(self) -> None:
        """Close the file without the summary (after a write error such as a full disk)."""
        self._closed = True
        self._file.close()


def _bytes(frame: Any) -> Any:
    return frame.buffer if hasattr(frame, "buffer") else frame


# ------------------------------------------------------------------------ reading

@dataclasses.dataclass
class ChannelInfo:
    topic: str
    schema: str
    message_encoding: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclasses.dataclass
class BagInfo:
    path: str
    size: int
    complete: bool
    compression: str
    chunks: int
    start_ns: int
    end_ns: int
    channels: list[ChannelInfo]
    problem: str = ""

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    @property
    def messages(self) -> int:
        return sum(c.count for c in self.channels)


def read_info(path: str) -> BagInfo:
    """What a recording holds. A file without a summary (an interrupted recording) is read
    through, up to its last complete chunk, and comes back with ``complete`` False."""
    size = _size(path)
    with open(path, "rb") as f:
        summary = _summary(f, path)
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            channels = {}
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                channels[cid] = ChannelInfo(ch.topic, schema.name if schema else "",
                                            ch.message_encoding,
                                            stats.channel_message_counts.get(cid, 0))
            _channel_times(f, channels)
            kinds = {c.compression for c in summary.chunk_indexes}
            return BagInfo(path, size, True, ",".join(sorted(kinds)) or "none",
                           len(summary.chunk_indexes), stats.message_start_time,
                           stats.message_end_time, _sorted(channels.values()))
        f.seek(0)
        channels, problem = {}, ""
        start = end = 0
        reader = NonSeekingReader(f)
        try:
            for schema, ch, msg in reader.iter_messages(log_time_order=False):
                info = channels.get(ch.id)
                if info is None:
                    info = channels[ch.id] = ChannelInfo(ch.topic, schema.name if schema else "",
                                                         ch.message_encoding, 0, msg.log_time)
                info.count += 1
                info.first_ns = min(info.first_ns, msg.log_time)
                info.last_ns = max(info.last_ns, msg.log_time)
                start = msg.log_time if start == 0 else min(start, msg.log_time)
                end = max(end, msg.log_time)
        except Exception as exc:  # the torn end: a short record, or a chunk the decompressor
            problem = f"{type(exc).__name__}: {exc}"  # or the CRC check refuses
        return BagInfo(path, size, False, "", -1, start, end, _sorted(channels.values()),
                       problem or "no summary")


def _channel_times(f: Any, channels: dict[int, ChannelInfo]) -> None:
    """First and last log time of each channel: its first and last messages, read through
    the index (one chunk each)."""
    reader = SeekingReader(f)
    for info in channels.values():
        if info.count == 0:
            continue
        first = next(reader.iter_messages(topics=[info.topic]), None)
        last = next(reader.iter_messages(topics=[info.topic], reverse=True), None)
        if first is not None and last is not None:
            info.first_ns, info.last_ns = first[2].log_time, last[2].log_time


def _sorted(channels: Iterable[ChannelInfo]) -> list[ChannelInfo]:
    return sorted(channels, key=lambda c: (source_topic(c.topic) or c.topic,
                                           source_topic(c.topic) is None, c.topic))


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror}") from None


def _summary(f: Any, path: str) -> Any:
    """The file's summary, or None when it has none (an interrupted recording)."""
    magic = f.read(8)
    if magic != b"\x89MCAP0\r\n":
        raise BagError(f"{path} is not an MCAP file")
    f.seek(0)
    try:
        return SeekingReader(f).get_summary()
    except (McapError, EOFError, ValueError, OSError):
        return None
    except Exception:  # a truncated footer fails in assorted ways
        return None


@dataclasses.dataclass(frozen=True)
class Recorded:
    """One message of a lossless channel: its topic, type, times (ns) and frames after the
    topic one (the msgpack body, then the array payloads)."""

    topic: str
    schema: str
    log_time: int
    publish_time: int
    frames: list[memoryview]


def iter_recorded(path: str, topics: Iterable[str] = (), start_ns: int | None = None,
                  end_ns: int | None = None) -> Iterator[Recorded]:
    """The lossless messages of a recording in log-time order; ``topics``: cambio topic names
    or fnmatch patterns (empty: all); ``start_ns``/``end_ns``: log-time bounds (inclusive,
    exclusive). An incomplete file is read up to its last complete chunk, in file order."""
    patterns = list(topics)
    _size(path)
    with open(path, "rb") as f:
        summary = _summary(f, path)
        f.seek(0)
        if summary is not None:
            wanted = [c.topic for c in summary.channels.values()
                      if c.message_encoding == MESSAGE_ENCODING
                      and _matches(source_topic(c.topic), patterns)]
            if not wanted:
                return
            items = SeekingReader(f).iter_messages(topics=wanted, starting_at=start_ns,
                                                   ending_before=end_ns)
        else:
            items = NonSeekingReader(f).iter_messages(log_time_order=False)
        with contextlib.suppress(McapError, EOFError):
            for schema, ch, msg in _guarded(items):
                topic = source_topic(ch.topic)
                if (topic is None or ch.message_encoding != MESSAGE_ENCODING
                        or not _matches(topic, patterns)):
                    continue
                if (start_ns is not None and msg.log_time < start_ns) or (
                        end_ns is not None and msg.log_time >= end_ns):
                    continue
                yield Recorded(topic, schema.name if schema else "",
                               msg.log_time, msg.publish_time, unpack_frames(msg.data))


def _guarded(items: Iterator[Any]) -> Iterator[Any]:
    """``items`` until the first record that cannot be read (the torn end of a file)."""
    while True:
        try:
            item = next(items)
        except StopIteration:
            return
        except (McapError, EOFError, ValueError, OSError, KeyError):
            return
        except Exception:  # a truncated chunk can fail inside the decompressor
            return
        yield item


def _matches(topic: str | None, patterns: list[str]) -> bool:
    """Whether the cambio ``topic`` (None: a channel that stores none) is selected."""
    if topic is None:
        return False
    return not patterns or any(fnmatch.fnmatchcase(topic, p) for p in patterns)
