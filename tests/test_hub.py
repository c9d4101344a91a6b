"""The daemon's hub: its snapshot, the latched emergency stop, and the event bus."""

import threading

from navigation.daemon.hub import _SUBSCRIBER_EVENTS, Hub


def test_the_snapshot_shows_status_tick_trip_and_live_parts():
    hub = Hub()
    hub.set_status("trip", "carrying 2 deliveries")
    hub.set_trip({"recipients": ["Ana"]})
    hub.tick("CRUISING", (1.23456, -0.0049, 12.3456))
    hub.set_live(lambda: {"battery_v": 12.4})
    snap = hub.snapshot()
    assert snap["state"] == "trip"
    assert snap["status"] == "carrying 2 deliveries"
    assert snap["mission_state"] == "CRUISING"
    assert snap["estimate"] == {"x_m": 1.235, "y_m": -0.005, "yaw_deg": 12.35}
    assert snap["trip"] == {"recipients": ["Ana"]}
    assert snap["battery_v"] == 12.4
    assert snap["estop"] is False


def test_the_trip_ending_clears_the_mission_state():
    hub = Hub()
    hub.set_trip({"recipients": ["Ana"]})
    hub.tick("READING", (0.0, 0.0, 0.0))
    hub.set_trip(None)
    assert hub.snapshot()["mission_state"] is None


def test_a_failing_live_part_leaves_the_rest_of_the_snapshot():
    hub = Hub()
    hub.set_status("idle", "waiting for deliveries")
    hub.set_live(lambda: 1 / 0)
    snap = hub.snapshot()
    assert snap["state"] == "idle" and "battery_v" not in snap


def test_stop_runs_every_action_even_after_one_fails_and_stays_latched():
    hub = Hub()
    ran = []
    hub.on_stop(lambda: ran.append("base"))
    hub.on_stop(lambda: 1 / 0)
    hub.on_stop(lambda: ran.append("trip"))
    hub.set_status("trip", "")
    hub.press_stop("the page")
    assert ran == ["base", "trip"]
    assert hub.estop and hub.snapshot()["state"] == "estop"
    assert "the page" in hub.estop_why
    hub.set_status("idle", "")  # the daemon's own state does not release it
    assert hub.snapshot()["state"] == "estop"
    hub.resume("the operator")
    assert not hub.estop and hub.snapshot()["state"] == "idle"


def test_a_removed_stop_action_is_not_run():
    hub = Hub()
    ran = []
    remove = hub.on_stop(lambda: ran.append(1))
    remove()
    remove()  # twice is harmless
    hub.press_stop("x")
    assert ran == []


def test_events_reach_every_subscriber_in_order_and_wake_it():
    hub = Hub()
    woken = threading.Event()
    first, second = hub.subscribe(woken.set), hub.subscribe()
    hub.publish("job", {"id": 1})
    hub.publish("job", {"id": 2})
    assert woken.is_set()
    for events in (first, second):
        assert [events.get_nowait() for _ in range(2)] == [
            ("job", {"id": 1}),
            ("job", {"id": 2}),
        ]
        assert events.empty()


def test_a_subscriber_that_falls_behind_loses_its_oldest_events():
    hub = Hub()
    events = hub.subscribe()
    for i in range(_SUBSCRIBER_EVENTS + 3):
        hub.publish("n", i)
    got = [events.get_nowait()[1] for _ in range(events.qsize())]
    assert got == list(range(3, _SUBSCRIBER_EVENTS + 3))


def test_a_wake_whose_loop_has_closed_does_not_stop_the_others():
    hub = Hub()

    def closed() -> None:
        raise RuntimeError("Event loop is closed")

    gone = hub.subscribe(closed)
    alive = hub.subscribe()
    hub.publish("job", 1)
    assert gone.get_nowait() == ("job", 1)
    assert alive.get_nowait() == ("job", 1)


def test_an_unsubscribed_queue_gets_nothing_more():
    hub = Hub()
    woken = []
    events = hub.subscribe(lambda: woken.append(1))
    hub.unsubscribe(events)
    hub.unsubscribe(events)  # twice is harmless
    hub.publish("job", 1)
    assert events.empty() and woken == []
