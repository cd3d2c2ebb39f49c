"""rosbag2 MCAP bags, written the way ``ros2 bag record -s mcap`` (Jazzy) writes them.

Layout: a directory ``<name>/`` holding ``<name>_0.mcap`` and ``metadata.yaml`` (rosbag2 metadata
version 9). The MCAP file has profile ``ros2``; one Schema per type (``pkg/msg/Type``, ``ros2msg``,
text from :mod:`quad_bag.schema`); one Channel per topic (encoding ``cdr``, metadata
``offered_qos_profiles`` and ``topic_type_hash``); a ``rosbag2`` Metadata record holding the
serialized bag metadata (written when the bag opens and again when it closes, as rosbag2's
SequentialWriter does); messages in chunks (optionally zstd-compressed) with message indexes; and a
summary (schemas, channels, statistics, chunk and metadata indexes, summary offsets).

While a writer has the file open it holds an exclusive ``flock`` on it (released when it closes
the bag or its process ends), so a reader can tell a bag still being written
(:func:`quad_bag.reader.being_written`) from one cut short.

Crash safety: schemas, channels and metadata go to the file as soon as they are known, every chunk
goes out in one unbuffered write when it is full, so a SIGKILL loses only the chunk being filled.
:func:`recover` turns such a truncated file back into a complete bag.
"""
from __future__ import annotations

import argparse
import array
import fcntl
import json
import os
import re
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import yaml
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)

from quad_bag.reader import MAGIC, BagError, BagReader
from quad_bag.schema import MessageDefinition, message_definition, type_hash as installed_type_hash

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9  # rosbag2 Jazzy (QoS profiles as a YAML sequence of named policies)
PROFILE = "ros2"
LIBRARY = "quad_bag.writer"
COMPRESSIONS = ("none", "zstd")
DEFAULT_CHUNK_SIZE = 768 * 1024  # bytes; libmcap's default chunk size, which rosbag2 keeps
ZSTD_LEVEL = 1  # ours: fast, the data rate of a run is well under 1 MB/s of wall time
_pack_message_header = struct.Struct("<BQHIQQ").pack  # opcode, record length, channel, sequence, log, publish
_OP_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_INDEX_HEADER = struct.Struct("<BQHI")  # opcode, record length, channel, byte length of entries
# A Chunk record up to its records (mcap.records.Chunk.write's layout): opcode, record length,
# message start and end time, uncompressed size and CRC, then the compression's name and the records'
# byte length around the name.
_CHUNK_HEAD = struct.Struct("<BQQQQII")
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8
_PLAIN = re.compile(r"[A-Za-z0-9_./\-]+")


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[]"
    if isinstance(value, dict):
        return "~"
    text = str(value)
    if _PLAIN.fullmatch(text) and yaml.safe_load(text) == text:
        return text
    return json.dumps(text)


def _block(value: Any, col: int) -> list[str]:
    pad = " " * col
    if isinstance(value, dict) and value:
        lines = []
        for key, item in value.items():
            if isinstance(item, (dict, list, tuple)) and item:
                lines.append(f"{pad}{key}:")
                lines.extend(_block(item, col + 2))
            else:
                lines.append(f"{pad}{key}: {_scalar(item)}")
        return lines
    if isinstance(value, (list, tuple)) and value:
        lines = []
        for item in value:
            if isinstance(item, (dict, list, tuple)) and item:
                sub = _block(item, col + 2)
                lines.append(pad + "- " + sub[0][col + 2:])
                lines.extend(sub[1:])
            else:
                lines.append(f"{pad}- {_scalar(item)}")
        return lines
    return [pad + _scalar(value)]


def yaml_text(value: Any) -> str:
    """Block YAML laid out as yaml-cpp's ``YAML::Dump`` lays it out (what rosbag2 writes): two-space
    indents, sequences indented under their key, ``~`` for null, ``""`` for empty strings."""
    return "\n".join(_block(value, 0))


def _qos_structure(qos_yaml: str) -> Any:
    """The offered QoS profiles as a YAML structure (metadata.yaml v9 nests them; the channel
    metadata holds the same YAML as a string)."""
    return (yaml.safe_load(qos_yaml) if qos_yaml else None) or []


def _record(record: Any) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str


class BagWriter:
    """Writes one rosbag2 MCAP bag. ``add_topic`` each topic, ``write`` serialized CDR messages,
    ``close`` (idempotent; also on ``with`` exit) writes the summary and ``metadata.yaml``."""

    def __init__(self, path: str | Path, compression: str = "none", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 ros_distro: str | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"bag compression {compression!r} is not one of {', '.join(COMPRESSIONS)}")
        if chunk_size < 1:
            raise BagError(f"bag chunk size must be positive, got {chunk_size}")
        self.path = Path(path)
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self.compression = compression
        self.chunk_size = chunk_size
        self.ros_distro = ros_distro if ros_distro is not None else os.environ.get("ROS_DISTRO", "jazzy")
        for existing in (self.mcap_path, self.path / METADATA_FILE):
            if existing.exists():
                raise BagError(f"{existing} exists already, not overwriting")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._file = open(self.mcap_path, "xb", buffering=0)
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX)  # held while open: the bag is being written
        except OSError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc.strerror}") from None
        self._compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL) if compression == "zstd" else None
        self._closed = False
        self._pos = 0
        self._topics: dict[str, _Topic] = {}
        self._channel_of: dict[str, int] = {}
        self._schemas: list[Schema] = []
        self._schema_of: dict[str, int] = {}
        self._channels: list[Channel] = []
        self._counts = [0]  # per channel id (index 0 unused)
        self._index: list[list[int]] = [[]]  # per channel id: flat (log_time, offset) of the chunk
        # The chunk being filled: its first _fill bytes, in a buffer kept from chunk to chunk. Each
        # chunk in new memory of its own costs the fresh pages' faults: in a composed run they were
        # half of the process's page faults and a tenth of its time.
        self._chunk = bytearray(chunk_size)
        self._fill = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._start = self._end = 0
        self._emit(MAGIC + _record(Header(profile=PROFILE, library=LIBRARY)))
        self._write_metadata_record(self._bag_metadata(initial=True))

    # -- public API -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos_yaml: str = "[]", type_hash: str | None = None,
                  definition: MessageDefinition | None = None) -> int:
        """Register a topic (a Channel, and the Schema of its type the first time); returns its
        channel id. ``qos_yaml`` is the offered QoS profiles as rosbag2 serializes them (see
        :func:`quad_bag.recorder_params.qos_yaml`); the type hash and the definition default to the
        installed ones. Adding a topic again with the same type returns the same channel."""
        self._check_open()
        if name in self._topics:
            known = self._topics[name]
            if known.type_name != type_name:
                raise BagError(f"topic {name} is already in the bag as {known.type_name}, not {type_name}")
            return known.channel_id
        schema_id = self._schema_of.get(type_name)
        if schema_id is None:
            try:
                schema_def = definition or message_definition(type_name)
            except LookupError as exc:
                raise BagError(str(exc)) from None
            schema_id = len(self._schemas) + 1
            schema = Schema(id=schema_id, name=type_name, encoding=schema_def.encoding,
                            data=schema_def.text.encode())
            self._schemas.append(schema)
            self._schema_of[type_name] = schema_id
            self._emit(_record(schema))
        hash_string = installed_type_hash(type_name) if type_hash is None else type_hash
        channel_id = len(self._channels) + 1
        channel = Channel(id=channel_id, topic=name, message_encoding="cdr", schema_id=schema_id,
                          metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": hash_string})
        self._channels.append(channel)
        self._topics[name] = _Topic(name, type_name, channel_id, qos_yaml, hash_string)
        self._channel_of[name] = channel_id
        self._counts.append(0)
        self._index.append([])
        self._emit(_record(channel))
        return channel_id

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialized message (CDR bytes, as received) to the bag."""
        if self._closed:
            raise BagError(f"bag {self.path} is closed; cannot write {topic}")
        try:
            channel_id = self._channel_of[topic]
        except KeyError:
            raise BagError(f"topic {topic} was not added to bag {self.path}") from None
        chunk, at = self._chunk, self._fill
        index = self._index[channel_id]
        index.append(log_time_ns)
        index.append(at)
        header = _pack_message_header(_OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, 0, log_time_ns,
                                      publish_time_ns)
        end = at + len(header) + len(data)
        if end > len(chunk):  # a message larger than the room left: the buffer grows for good
            chunk.extend(bytes(end - len(chunk)))
        chunk[at:at + len(header)] = header
        chunk[at + len(header):end] = data
        self._fill = end
        self._counts[channel_id] += 1
        if end >= self.chunk_size:
            self.flush()

    def flush(self) -> None:
        """Write the chunk being filled (if any) to the file now."""
        if not self._fill:
            return
        data = memoryview(self._chunk)[:self._fill]
        try:
            times = [t for entries in self._index for t in entries[::2]]
            start, end = min(times), max(times)
            compression = "zstd" if self._compressor else ""
            compressed = self._compressor.compress(data) if self._compressor else data
            name = compression.encode()
            head = _CHUNK_HEAD.pack(Opcode.CHUNK, _CHUNK_FIXED + len(name) + len(compressed), start, end, len(data),
                                    zlib.crc32(data), len(name)) + name + struct.pack("<Q", len(compressed))
            chunk_offset = self._pos
            chunk_length = len(head) + len(compressed)
            index_offset = chunk_offset + chunk_length
            offsets: dict[int, int] = {}
            parts = [head, compressed]
            at = index_offset
            for channel_id, entries in enumerate(self._index):
                if not entries:
                    continue
                packed = array.array("Q", entries)
                if sys.byteorder != "little":
                    packed.byteswap()
                record = _INDEX_HEADER.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * len(entries), channel_id,
                                            8 * len(entries)) + packed.tobytes()
                offsets[channel_id] = at
                at += len(record)
                parts.append(record)
                entries.clear()
            for part in parts:
                self._emit(part)
            self._chunk_indexes.append(ChunkIndex(
                message_start_time=start, message_end_time=end,
                chunk_start_offset=chunk_offset, chunk_length=chunk_length, message_index_offsets=offsets,
                message_index_length=at - index_offset, compression=compression,
                compressed_size=len(compressed), uncompressed_size=len(data)))
            self._start = start if len(self._chunk_indexes) == 1 else min(self._start, start)
            self._end = max(self._end, end)
        finally:
            data.release()  # the buffer may grow again
        self._fill = 0

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {name: self._counts[t.channel_id] for name, t in self._topics.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Write the last chunk, the final ``rosbag2`` metadata, the summary and ``metadata.yaml``."""
        if self._closed:
            return
        self.flush()
        metadata = self._bag_metadata(initial=False)
        self._write_metadata_record(metadata)
        self._emit(_record(DataEnd(data_section_crc=0)))
        self._write_summary()
        self._file.close()
        self._closed = True
        tmp = self.path / (METADATA_FILE + ".tmp")
        tmp.write_text(yaml_text({"rosbag2_bagfile_information": metadata}) + "\n")
        tmp.replace(self.path / METADATA_FILE)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals --------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is closed")

    def _emit(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            written = self._file.write(view)
            view = view[written:]
        self._pos += len(data)

    def _bag_metadata(self, initial: bool) -> dict[str, Any]:
        """rosbag2's BagMetadata (yaml.hpp key order). At open, as SequentialWriter::init_metadata
        leaves it: no topics, starting time the largest time point."""
        total = 0 if initial else sum(self._counts)
        start = 2**63 - 1 if initial else (self._start if total else 0)
        duration = 0 if initial or not total else self._end - self._start
        file_name = self.mcap_path.name
        topics = [] if initial else [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": _qos_structure(t.qos_yaml),
                                "type_description_hash": t.type_hash},
             "message_count": self._counts[t.channel_id]}
            for t in self._topics.values()]
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": None,
            "ros_distro": self.ros_distro,
        }

    def _write_metadata_record(self, metadata: dict[str, Any]) -> None:
        data = _record(Metadata(name="rosbag2", metadata={"serialized_metadata": yaml_text(metadata)}))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(data), name="rosbag2"))
        self._emit(data)

    def _write_summary(self) -> None:
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = []
        statistics = Statistics(
            message_count=sum(self._counts), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._start, message_end_time=self._end,
            channel_message_counts={c.id: self._counts[c.id] for c in self._channels})
        for opcode, records in ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                                (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                                (Opcode.METADATA_INDEX, self._metadata_indexes)):
            if records:
                groups.append((opcode, b"".join(_record(r) for r in records)))
        body = bytearray()
        offsets = bytearray()
        for opcode, data in groups:
            offsets += _record(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(body),
                                             group_length=len(data)))
            body += data
        summary_offset_start = summary_start + len(body)
        body += offsets
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(body))
        self._emit(bytes(body) + _record(Footer(summary_start=summary_start,
                                                summary_offset_start=summary_offset_start,
                                                summary_crc=crc)) + MAGIC)


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` kept: messages per topic, and the bytes of the damaged tail it dropped."""

    counts: dict[str, int]
    dropped_bytes: int
    original: Path | None  # the damaged file, kept beside the new one (None when nothing was damaged)


def recover(path: str | Path, keep_original: bool = True) -> Recovery:
    """Rewrite a bag whose MCAP file was cut short (recorder killed, disk full) into a complete bag:
    every message of every complete chunk, the original schemas and channel metadata, a summary and
    ``metadata.yaml``. The damaged file is kept as ``<name>_0.mcap.truncated`` unless
    ``keep_original`` is false. A bag that is already complete is left as it is."""
    found = BagReader(path)
    if not found.truncated and (found.path / METADATA_FILE).is_file():
        return Recovery(found.counts(), 0, None)
    damaged = found.mcap_path.with_name(found.mcap_path.name + ".truncated")
    found.mcap_path.replace(damaged)
    (found.path / METADATA_FILE).unlink(missing_ok=True)
    writer = None
    try:
        writer = BagWriter(found.path, compression="zstd" if "zstd" in found.compressions else "none",
                           ros_distro=found.ros_distro or None)
        with writer:
            for channel in found.channels.values():
                schema = found.schemas[channel.schema_id]
                writer.add_topic(channel.topic, schema.name, channel.metadata.get("offered_qos_profiles", ""),
                                 channel.metadata.get("topic_type_hash", ""),
                                 MessageDefinition(schema.name, schema.encoding, schema.data.decode()))
            for message in found.messages():
                writer.write(message.topic, message.data, message.log_time, message.publish_time)
    except BaseException:
        if writer is not None:
            writer.mcap_path.unlink(missing_ok=True)
            (found.path / METADATA_FILE).unlink(missing_ok=True)
        damaged.replace(found.mcap_path)
        raise
    if not keep_original:
        damaged.unlink()
    return Recovery(writer.counts, found.dropped_bytes, damaged if keep_original else None)


def main(argv: Iterable[str] | None = None) -> int:
    """``python -m quad_bag.writer recover BAG_DIR``: repair a bag cut short."""
    parser = argparse.ArgumentParser(prog="python -m quad_bag.writer")
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("recover", help="rewrite a truncated bag into a complete one")
    rec.add_argument("bag")
    rec.add_argument("--discard-original", action="store_true", help="delete the damaged file afterwards")
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        result = recover(args.bag, keep_original=not args.discard_original)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    total = sum(result.counts.values())
    print(f"{args.bag}: {total} messages on {len(result.counts)} topics kept, "
          f"{result.dropped_bytes} damaged bytes dropped"
          + (f"; original kept as {result.original}" if result.original else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
