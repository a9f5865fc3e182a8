"""The dashboard never waits for a browser (bounded queues, oldest dropped) and listens on loopback unless told."""

import asyncio
import threading
import time

import pytest

from services.dashboard.config import DashboardConfigError, exposure_warning, is_loopback, parse_listen
from services.dashboard.fanout import Fanout


def test_a_browser_that_does_not_read_loses_the_oldest_and_the_publisher_never_waits():
    async def scenario():
        fan = Fanout(asyncio.get_running_loop(), queue_len=100)
        slow, fast = fan.add(), fan.add()
        slow.subject = fast.subject = "demo/s01"
        got: list[str] = []

        async def reader():
            while not got or got[-1] != "999":
                got.extend(await fast.take())

        task = asyncio.create_task(reader())
        t0 = time.perf_counter()

        def bus_thread():
            for i in range(1000):
                fan.publish(str(i), subject="demo/s01")
                if i % 20 == 0:
                    time.sleep(0.002)  # let the loop run, as a 60-Hz stream does

        th = threading.Thread(target=bus_thread)
        th.start()
        while th.is_alive():
            await asyncio.sleep(0.001)
        publish_s = time.perf_counter() - t0
        await asyncio.wait_for(task, 5)
        return publish_s, slow, got

    publish_s, slow, got = asyncio.run(scenario())
    assert publish_s < 2.0
    assert got == [str(i) for i in range(1000)]  # the reading browser lost nothing
    assert len(slow.items) == 100 and list(slow.items)[-1] == "999" and slow.dropped == 900


def test_messages_of_other_subjects_are_not_queued():
    async def scenario():
        fan = Fanout(asyncio.get_running_loop(), queue_len=5)
        c = fan.add()
        c.subject = "demo/s01"
        fan.publish("a", subject="demo/s02")
        fan.publish("b")  # for everyone (overview, events)
        fan.publish("c", subject="demo/s01")
        await asyncio.sleep(0.01)
        return list(c.items)

    assert asyncio.run(scenario()) == ["b", "c"]


def test_listen_address_and_loopback_warning():
    assert parse_listen("127.0.0.1:8770") == ("127.0.0.1", 8770)
    assert parse_listen("[::1]:9000") == ("::1", 9000)
    for bad in ("8770", "host:", "127.0.0.1:99999", ":80"):
        with pytest.raises(DashboardConfigError, match="HOST:PORT"):
            parse_listen(bad)
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert exposure_warning("127.0.0.1") is None
    assert "not loopback" in exposure_warning("0.0.0.0")
