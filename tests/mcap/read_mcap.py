"""Reads an MCAP file with Foxglove's `mcap` library (PyPI) and prints what it holds as JSON,
for vguide's tests to compare with what the server says (tests/tests/export.rs).

Every JSON message is decoded and validated against the JSON Schema its channel carries
(`jsonschema` from PyPI), and every message on a `foxglove.*` schema is also parsed into
Foxglove's own published message definition (PyPI `foxglove-schemas-protobuf`, through
protobuf's JSON mapping, which refuses unknown fields and wrong types); failures are listed
under "invalid", "foxglove_checked" counts the second check. Usage:

    python read_mcap.py FILE.mcap > summary.json
    python read_mcap.py --truncated FILE.mcap > summary.json

`--truncated` reads a file that may have been cut off (a server killed while recording): the
records are streamed from the start until the first one that is incomplete; "truncated" says
whether the file ended early, the counts are those of the complete part.
"""

import datetime
import importlib
import json
import sys

from google.protobuf import json_format

import jsonschema
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader


def _proto_json(value, key=None):
    """Foxglove's JSON encoding writes times as {sec, nsec}; protobuf's JSON mapping wants an
    RFC 3339 string for a Timestamp and "S.NNNNNNNNNs" for a Duration (`lifetime`)."""
    if isinstance(value, dict):
        if set(value) == {"sec", "nsec"}:
            sec, nsec = value["sec"], value["nsec"]
            if key == "lifetime":
                return f"{sec}.{nsec:09d}s"
            t = datetime.datetime.fromtimestamp(sec, tz=datetime.timezone.utc)
            return t.strftime("%Y-%m-%dT%H:%M:%S") + f".{nsec:09d}Z"
        return {k: _proto_json(v, k) for k, v in value.items()}
    if isinstance(value, list):
        return [_proto_json(v, key) for v in value]
    return value


def check_foxglove(out, schema_name, topic, value):
    """Parses a foxglove.* message into Foxglove's published protobuf definition."""
    name = schema_name.split(".", 1)[1]
    module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
    try:
        json_format.ParseDict(_proto_json(value), getattr(module, name)())
        out["foxglove_checked"] += 1
    except json_format.ParseError as e:
        out["invalid"].append(f"{topic}: not a {schema_name}: {e}")


def main(path):
    out = {"channels": {}, "messages": {}, "invalid": [], "metadata": [], "foxglove_checked": 0}
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        out["library"] = header.library
        out["profile"] = header.profile
        summary = reader.get_summary()
        out["has_summary"] = summary is not None
        if summary is not None and summary.statistics is not None:
            out["message_count"] = summary.statistics.message_count
            out["chunk_count"] = summary.statistics.chunk_count
            out["compression"] = sorted(
                {c.compression for c in summary.chunk_indexes}
            )
        for m in reader.iter_metadata():
            out["metadata"].append({"name": m.name, "metadata": dict(m.metadata)})
        validators = {}
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            info = out["channels"].setdefault(
                topic,
                {
                    "schema_name": schema.name if schema else None,
                    "schema_encoding": schema.encoding if schema else None,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                },
            )
            info["count"] += 1
            value = check(out, validators, schema, topic, message.data)
            out["messages"].setdefault(topic, []).append(
                {"log_time": message.log_time, "data": value}
            )
    json.dump(out, sys.stdout)


def check(out, validators, schema, topic, data):
    """Decodes one JSON message and checks it against its channel's JSON Schema and, for a
    foxglove.* schema, Foxglove's published definition; failures go to out["invalid"]."""
    value = json.loads(data)
    if schema is not None and schema.encoding == "jsonschema":
        if schema.id not in validators:
            doc = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(doc)
            validators[schema.id] = jsonschema.Draft202012Validator(doc)
        for err in validators[schema.id].iter_errors(value):
            out["invalid"].append(f"{topic}: {err.message}")
    if schema is not None and schema.name.startswith("foxglove."):
        check_foxglove(out, schema.name, topic, value)
    return value


def main_truncated(path):
    out = {"channels": {}, "invalid": [], "truncated": False, "error": None,
           "foxglove_checked": 0}
    schemas, channels, validators = {}, {}, {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    schema = schemas.get(channel.schema_id)
                    info = out["channels"].setdefault(
                        channel.topic,
                        {"schema_name": schema.name if schema else None, "count": 0},
                    )
                    info["count"] += 1
                    info["last_log_time"] = record.log_time
                    check(out, validators, schema, channel.topic, record.data)
        except Exception as e:  # the cut-off record: everything before it was read
            out["truncated"] = True
            out["error"] = f"{type(e).__name__}: {e}"
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if sys.argv[1] == "--truncated":
        main_truncated(sys.argv[2])
    else:
        main(sys.argv[1])
