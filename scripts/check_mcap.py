#!/usr/bin/env python3
"""Check an ssdem MCAP file: every message validates against the JSON Schema stored in the
file for its channel, point clouds decode to whole points, log times never go backwards on a
channel, and the expected topics are present.

    python scripts/check_mcap.py FILE.mcap [--frames N] [--breaks N] [--same-as OTHER.mcap]

With --same-as, the two files must also hold the same messages on every topic: the same log
times and the same bytes, in the same order (a stream written while a stage ran against the
export of its output, or against the stream of a resumed run).

Needs the `mcap` and `jsonschema` packages (scripts/requirements.txt).
"""
import argparse
import base64
import hashlib
import json
import sys
from collections import Counter

import jsonschema
from mcap.reader import make_reader

TOPICS = {"/silica": "foxglove.PointCloud", "/grains": "foxglove.SceneUpdate", "/walls": "foxglove.SceneUpdate",
          "/joint_breaks": "foxglove.SceneUpdate", "/series": "ssdem.Series"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mcap")
    ap.add_argument("--frames", type=int, help="expected number of frames (point clouds)")
    ap.add_argument("--breaks", type=int, help="expected number of joint-break markers")
    ap.add_argument("--same-as", help="another MCAP that must hold the same messages, topic by topic")
    a = ap.parse_args()
    bad = []
    counts = Counter()
    markers = 0
    last = {}
    validators = {}
    with open(a.mcap, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        comp = {ci.compression for ci in summary.chunk_indexes} if summary else set()
        if comp != {"zstd"}:
            bad.append(f"chunk compression {comp}, expected zstd")
        for schema, channel, msg in r.iter_messages():
            if schema.encoding != "jsonschema" or channel.message_encoding != "json":
                bad.append(f"{channel.topic}: encodings {schema.encoding}/{channel.message_encoding}")
                continue
            want = TOPICS.get(channel.topic)
            if want != schema.name:
                bad.append(f"{channel.topic}: schema {schema.name}, expected {want}")
            if schema.id not in validators:
                s = json.loads(schema.data)
                cls = jsonschema.validators.validator_for(s)
                cls.check_schema(s)
                validators[schema.id] = cls(s)
            doc = json.loads(msg.data)
            errs = list(validators[schema.id].iter_errors(doc))
            if errs:
                bad.append(f"{channel.topic} at {msg.log_time}: {errs[0].message}")
            if last.get(channel.topic, -1) > msg.log_time:
                bad.append(f"{channel.topic}: log time goes back at {msg.log_time}")
            last[channel.topic] = msg.log_time
            counts[channel.topic] += 1
            if channel.topic == "/silica":
                raw = base64.b64decode(doc["data"])
                if len(raw) % doc["point_stride"]:
                    bad.append(f"/silica at {msg.log_time}: {len(raw)} bytes is not a whole number of points")
                t = doc["timestamp"]
                if t["sec"] * 1_000_000_000 + t["nsec"] != msg.log_time:
                    bad.append(f"/silica: timestamp {t} differs from log time {msg.log_time}")
            if channel.topic == "/joint_breaks":
                markers += len(doc["entities"])
    for t in TOPICS:
        if counts[t] == 0 and t != "/joint_breaks":
            bad.append(f"no message on {t}")
    if a.frames is not None and counts["/silica"] != a.frames:
        bad.append(f"{counts['/silica']} frames, expected {a.frames}")
    if a.breaks is not None and markers != a.breaks:
        bad.append(f"{markers} joint-break markers, expected {a.breaks}")
    if a.same_as:
        mine, theirs = messages(a.mcap), messages(a.same_as)
        for t in sorted(set(mine) | set(theirs)):
            x, y = mine.get(t, []), theirs.get(t, [])
            if x != y:
                k = next((i for i, (u, v) in enumerate(zip(x, y)) if u != v), min(len(x), len(y)))
                bad.append(f"{t}: {len(x)} messages against {len(y)} in {a.same_as}, first differing at message {k}")
    for b in bad[:20]:
        print("BAD:", b, file=sys.stderr)
    print(f"{a.mcap}: " + ", ".join(f"{t} {counts[t]}" for t in TOPICS) + f"; {markers} break markers; "
          + ("all messages valid" if not bad else f"{len(bad)} problems"))
    return 1 if bad else 0


def messages(path):
    """Topic -> [(log time, SHA-256 of the message bytes)], in file order."""
    out = {}
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((msg.log_time, hashlib.sha256(msg.data).hexdigest()))
    return out


if __name__ == "__main__":
    sys.exit(main())
