"""A recording's trials as the runtime takes them and as the recorder logged them, read with
Python `rosbags` (docs/design.md §2, §2a).

`read_trials(recording)` gives each trial's probes (the contacts in the runtime's dict shape),
its ControllerEvents and its TrialEvents in log order; `session_seed(recording)` the seed of the
`graspbag` MCAP metadata record (rosbags does not read metadata records: they are read here,
from the top-level records of each .mcap file).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader

PROBE_TOPIC = '/tactile/probe'
CONTROLLER_TOPIC = '/grasp/controller'
TRIAL_TOPIC = '/grasp/trial'

FINGERS = {0: 'T', 1: '1', 2: '2'}
CONTROLLER_EVENTS = {0: 'ACTIVATED', 1: 'CONVERGED'}
TRIAL_EVENTS = {0: 'STARTED', 1: 'ENDED'}

MCAP_MAGIC = b'\x89MCAP0\r\n'
OP_METADATA = 0x0C
OP_FOOTER = 0x02


@dataclass
class LoggedTrial:
    trial_id: int
    probes: list[list[dict[str, Any]]] = field(default_factory=list)
    probe_indices: list[int] = field(default_factory=list)
    # (event, probe_index, contact_set), in log order
    controller_events: list[tuple[str, int, str]] = field(default_factory=list)
    # dicts with event, end_reason, mu0, score, object label; in log order
    trial_events: list[dict[str, Any]] = field(default_factory=list)


def _contact(c: Any) -> dict[str, Any]:
    return {
        'finger': FINGERS[c.finger],
        'in_contact': bool(c.in_contact),
        'position': [c.position.x, c.position.y, c.position.z],
        'normal': [c.normal.x, c.normal.y, c.normal.z],
        'normal_force': c.normal_force,
    }


def read_trials(recording: Path) -> list[LoggedTrial]:
    """The recording's trials, in the order they started."""
    trials: dict[int, LoggedTrial] = {}

    def trial(trial_id: int) -> LoggedTrial:
        return trials.setdefault(trial_id, LoggedTrial(trial_id))

    with AnyReader([recording]) as reader:
        wanted = [c for c in reader.connections
                  if c.topic in (PROBE_TOPIC, CONTROLLER_TOPIC, TRIAL_TOPIC)]
        for conn, _time, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            t = trial(msg.trial_id)
            if conn.topic == PROBE_TOPIC:
                t.probes.append([_contact(c) for c in msg.contacts])
                t.probe_indices.append(msg.probe_index)
            elif conn.topic == CONTROLLER_TOPIC:
                t.controller_events.append(
                    (CONTROLLER_EVENTS[msg.event], msg.probe_index, msg.contact_set))
            else:
                t.trial_events.append({
                    'event': TRIAL_EVENTS[msg.event],
                    'end_reason': msg.end_reason,
                    'mu0': msg.mu0,
                    'score': msg.score,
                    'label': msg.object.label,
                })
    return list(trials.values())


def _string(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from('<I', buf, pos)
    return buf[pos + 4:pos + 4 + n].decode('utf-8'), pos + 4 + n


def metadata_records(mcap: Path) -> dict[str, dict[str, str]]:
    """The Metadata records of an MCAP file by name: its top-level records, read in order (a
    chunk is skipped whole; metadata records are never inside one)."""
    data = mcap.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise ValueError(f'{mcap}: not an MCAP file')
    records: dict[str, dict[str, str]] = {}
    pos = len(MCAP_MAGIC)
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        body = data[pos + 9:pos + 9 + length]
        pos += 9 + length
        if op == OP_FOOTER:
            break
        if op != OP_METADATA:
            continue
        name, at = _string(body, 0)
        (map_len,) = struct.unpack_from('<I', body, at)
        at += 4
        end = at + map_len
        entries: dict[str, str] = {}
        while at < end:
            key, at = _string(body, at)
            value, at = _string(body, at)
            entries[key] = value
        records[name] = entries
    return records


def session_seed(recording: Path) -> int:
    """The session seed: the `simulator` key of the recording's `graspbag` metadata record."""
    files = sorted(recording.glob('*.mcap')) if recording.is_dir() else [recording]
    for mcap in files:
        record = metadata_records(mcap).get('graspbag')
        if record is not None:
            return int(json.loads(record['simulator'])['seed'])
    raise ValueError(f'{recording}: no graspbag metadata record with a simulator seed')
