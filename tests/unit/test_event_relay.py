"""The event bus across replicas: forwarders, injected events, resuming by Last-Event-ID."""

from __future__ import annotations

import asyncio
import threading

from ozmimic.bus.events import EventBus, LiveEvent
from ozmimic.bus.relay import MAX_PAYLOAD_BYTES, decode, encode
from ozmimic.db.engine import psycopg_conninfo


def test_forwarders_see_published_events_but_not_injected_ones() -> None:
    bus = EventBus()
    forwarded: list[LiveEvent] = []
    bus.add_forwarder(forwarded.append)
    mine = bus.publish("decision", 7, 1, "robot-1", action="present")
    bus.inject(LiveEvent("other-1", "observation", 7, 1, "robot-1", {}))
    assert forwarded == [mine]
    bus.remove_forwarder(forwarded.append)
    bus.publish("decision", 7, 2, "robot-1")
    assert forwarded == [mine]


def test_encode_decode_round_trip_keeps_id_and_drops_oversized_payloads() -> None:
    bus = EventBus()
    event = bus.publish("observation", 3, 2, "robot-1", belief={"g_more": {"true": 0.4}})
    origin, back = decode(encode(event, "replica-a"))
    assert origin == "replica-a"
    assert (back.id, back.type, back.dialog_id, back.turn, back.payload) == (
        event.id,
        "observation",
        3,
        2,
        {"belief": {"g_more": {"true": 0.4}}},
    )
    huge = bus.publish("dialog.opened", 4, 1, "robot-1", blob="x" * (2 * MAX_PAYLOAD_BYTES))
    text = encode(huge, "replica-a")
    assert len(text.encode()) <= MAX_PAYLOAD_BYTES
    assert decode(text)[1].payload == {"truncated": True}


def test_replay_after_an_injected_event_resumes_by_position() -> None:
    async def scenario() -> list[str]:
        bus = EventBus()
        bus.bind(asyncio.get_running_loop())
        bus.publish("decision", 1, 1, "r")
        bus.inject(LiveEvent("remote-5", "observation", 1, 1, "r", {}))
        later = bus.publish("decision", 1, 2, "r")
        stream = bus.subscribe(last_event_id="remote-5")
        first = await asyncio.wait_for(stream.__anext__(), 1.0)
        await stream.aclose()
        return [first.id, later.id]

    # In a thread of its own: another test's event loop may be running in this one.
    result: list[list[str]] = []
    runner = threading.Thread(target=lambda: result.append(asyncio.run(scenario())))
    runner.start()
    runner.join(10)
    replayed, expected = result[0]
    assert replayed == expected


def test_psycopg_conninfo_drops_the_sqlalchemy_driver() -> None:
    url = "postgresql+psycopg://user:secret@db:5432/ozmimic"
    assert psycopg_conninfo(url) == "postgresql://user:secret@db:5432/ozmimic"
