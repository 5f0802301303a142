"""Helpers of the bag tests: copies of MCAP files written by the ``mcap`` library's writer."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def rewrite_mcap(source: Path, target: Path, **options: Any) -> None:
    """
    Copy an MCAP file's schemas, channels and messages with the ``mcap`` library's writer.

    ``options`` go to ``mcap.writer.Writer`` (chunk size, compression, index types, CRCs), so a
    test can read the same messages from a file laid out differently.

    """
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with source.open('rb') as stream, target.open('wb') as out:
        reader = make_reader(stream)
        summary = reader.get_summary()
        writer = Writer(out, **options)
        writer.start(profile='ros2')
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data)
                   for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                 schemas[c.schema_id], c.metadata)
                    for cid, c in summary.channels.items()}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        writer.finish()
