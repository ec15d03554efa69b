"""Reads an MCAP file with Foxglove's `mcap` library (PyPI) and prints what it holds as JSON,
for vguide's tests to compare with what the server says (tests/tests/export.rs).

Every JSON message is decoded and validated against the JSON Schema its channel carries
(`jsonschema` from PyPI); failures are listed under "invalid". Usage:

    python read_mcap.py FILE.mcap > summary.json
"""

import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path):
    out = {"channels": {}, "messages": {}, "invalid": [], "metadata": []}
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
            value = json.loads(message.data)
            if schema is not None and schema.encoding == "jsonschema":
                if schema.id not in validators:
                    doc = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(doc)
                    validators[schema.id] = jsonschema.Draft202012Validator(doc)
                for err in validators[schema.id].iter_errors(value):
                    out["invalid"].append(f"{topic}: {err.message}")
            out["messages"].setdefault(topic, []).append(
                {"log_time": message.log_time, "data": value}
            )
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
