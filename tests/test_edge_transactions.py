"""The SPI master transaction (edge/transactions.py) against the scripted slave, the units' own
engine firmware/common/hw_spi_slave.c (build/host/libspislave.so through ctypes), with faults injected: FAIL replies, missing ACKs, bad reply
parity and CRC, noise between frames, a unit reset. Nothing wrong may come out; nothing retryable
may be lost. The 2016 form's tests run the edge with protocol "2016", the v2 form's with the default."""

import pytest

from hexwire.edge.clock import ManualClock
from hexwire.edge.config import EdgeConfig
from hexwire.edge.scripted import FakeMotorUnit, FakeSensorUnit, Fault, ScriptedBus, ScriptedSlave
from hexwire.edge.transactions import Job, Link
from hexwire.edge import messages
from hexwire.frame import encode_frame, to_v2

CFG = EdgeConfig.defaults(protocol="2016")
CFG_V2 = EdgeConfig.defaults()
SENSOR_REPLY = bytes.fromhex("90 07 0C 21 23 29 FF 01 81")  # IR 12 33 35 41 255 cm, LIDAR 385 cm


def rig(unit=None, hz=25_000, cfg=CFG):
    clock = ManualClock()
    unit = unit or FakeSensorUnit()
    bus = ScriptedBus(ScriptedSlave(unit), hz, clock)
    return clock, bus, Link("sensor" if isinstance(unit, FakeSensorUnit) else "motor", bus, clock, cfg), unit


def attempt(clock, link, job):
    clock.wait_until(link.ready_at_ns)
    return link.run(job)


SENSOR_JOB = Job.request("sensor_data", 0x24)


# ---- the scripted slave is the C engine: it behaves as its own tests say (firmware/tests/test_spi_slave.c) --
def test_twin_data_request_ack_then_reply_then_idle():
    clock, bus, _, _ = rig()
    miso = bus.xfer(bytes.fromhex("00 09 24") + bytes(11))
    assert miso[3] == 0x0F
    assert miso[4:13] == SENSOR_REPLY
    assert miso[13] == 0x00


def test_twin_2016_sequence_in_separate_transfers():
    clock, bus, _, _ = rig()
    bus.xfer(b"\x00")
    bus.xfer(b"\x09\x24")
    assert bus.xfer(b"\x00") == b"\x0f"
    got = b"".join(bus.xfer(b"\x00") for _ in range(9))
    assert got == SENSOR_REPLY


def test_twin_parity_failure_gets_fail_and_nothing_runs():
    clock, bus, _, motor = rig(FakeMotorUnit())
    miso = bus.xfer(bytes.fromhex("00 87 04 FF 7F 81 00 00"))
    assert miso[-1] == 0x1F
    assert motor.received == []


def test_twin_drops_a_half_frame_after_the_stale_timeout():
    clock, bus, _, motor = rig(FakeMotorUnit())
    bus.xfer(bytes.fromhex("00 87 04 FF"))  # half a walk frame
    clock.advance_ns((CFG.slave_stale_ms + 1) * 1_000_000)
    miso = bus.xfer(bytes.fromhex("00 87 04 FF 7F 81 01 00"))
    assert miso[-1] == 0x0F
    assert motor.walks() == [bytes.fromhex("FF 7F 81 01")]


# ---- the master side ---------------------------------------------------------------------------
def test_request_reads_ack_and_a_checked_reply_in_one_transfer():
    clock, bus, link, _ = rig()
    res = attempt(clock, link, SENSOR_JOB)
    assert res.ok and res.cause is None
    assert res.values == {"ir_down": 0.12, "ir_fl": 0.33, "ir_bl": 0.35, "ir_fr": 0.41, "ir_br": None, "lidar": 3.85}
    assert bus.transfers == 1 and bus.bytes == 13
    assert [(f.direction, f.data, f.message) for f in res.frames] == [
        ("mosi", bytes.fromhex("09 24"), "data_request"), ("miso", SENSOR_REPLY, "sensor_data")]
    assert res.end_ns == 13 * 8 * 40_000  # 25 kHz: 40 us per bit
    assert link.stats.bus_s == pytest.approx(13 * 8 / 25_000)


def test_variable_length_reply_takes_a_second_transfer_of_exactly_its_length():
    clock, bus, link, motor = rig(FakeMotorUnit())
    motor.debug.extend(["gait ok", ""])
    res = attempt(clock, link, Job.request("debug_string", 0x23))
    assert res.ok and res.values == {"seq": 1, "text": "gait ok"}
    assert bus.transfers == 2 and bus.bytes == 1 + 2 + 1 + 2 + 1 + 7  # garbage, request, ACK, type+length, seq+text


def test_command_is_acked_and_delivered():
    clock, bus, link, motor = rig(FakeMotorUnit())
    res = attempt(clock, link, Job("walk", messages.walk_frame(1.0, 0.0, 0.01, True)))
    assert res.ok
    assert motor.walks() == [bytes.fromhex("FF 7F 81 01")]  # 0.01 -> 129, as in 2016
    assert bus.bytes == 1 + 6 + 1


@pytest.mark.parametrize("fault,cause", [
    (Fault("refuse"), "fail"),
    (Fault("spi_off"), "no_ack"),
    (Fault("spi_off", off_byte=0xFF), "no_ack"),
    (Fault("flip_mosi", index=2, bit=4), "fail"),          # noise on MOSI: the slave sees bad parity
    (Fault("flip_miso", index=-1, bit=0), "reply_parity"),  # noise on MISO: the master sees bad parity
    (Fault("flip_miso", index=4, bit=1), "reply_parity"),   # the reply's type byte
    (Fault("flip_miso", index=5, bit=4), "reply_bad"),      # its length byte: 0x17, over the limit
    (Fault("noise_before", noise=bytes([0x87, 0x04])), "no_ack"),  # slave out of step mid-frame
])
def test_each_fault_is_caught_counted_and_the_retry_gets_the_truth(fault, cause):
    clock, bus, link, _ = rig()
    bus.inject(fault)
    bad = attempt(clock, link, SENSOR_JOB)
    assert not bad.ok and bad.cause == cause and bad.values is None
    assert link.stats.errors[cause] == 1
    assert link.ready_at_ns - bad.end_ns == CFG.retry_backoff_ms * 1_000_000
    good = attempt(clock, link, SENSOR_JOB)
    assert good.ok and good.reply.to_bytes() == SENSOR_REPLY
    assert link.stats.retries == 1 and link.failures_in_row == 0
    if cause == "reply_parity":
        assert link.stats.parity_failures == 1 and link.stats.fails == 0
    if cause in ("fail", "no_ack"):
        assert link.stats.fails == 1 and link.stats.parity_failures == 0


def test_bad_reply_frame_is_published_raw_with_its_error():
    clock, bus, link, _ = rig()
    bus.inject(Fault("flip_miso", index=-1, bit=0))
    res = attempt(clock, link, SENSOR_JOB)
    miso = [f for f in res.frames if f.direction == "miso"]
    assert len(miso) == 1 and miso[0].message is None and miso[0].error.startswith("payload_parity")


def test_wrong_reply_is_not_taken_for_the_requested_one():
    class Liar(FakeSensorUnit):
        def on_request(self, requested_id):
            return encode_frame(0x25, bytes(5))
    clock, bus, link, _ = rig(Liar())
    res = attempt(clock, link, SENSOR_JOB)
    assert not res.ok and res.cause == "wrong_reply" and res.values is None


def test_bad_field_in_a_reply_is_refused():
    clock, bus, link, motor = rig(FakeMotorUnit())
    motor.on_request = lambda rid: encode_frame(0x03, b"\x07")  # busy flag 7: not a bool
    res = attempt(clock, link, Job.request("busy_rotating", 0x03))
    assert not res.ok and res.cause == "reply_bad" and "not 0 or 1" in res.detail


def test_backoff_grows_and_is_bounded_and_always_outlasts_the_stale_timeout():
    clock, bus, link, _ = rig()
    waits = []
    for _ in range(5):
        bus.inject(Fault("spi_off"))
        res = attempt(clock, link, SENSOR_JOB)
        waits.append((link.ready_at_ns - res.end_ns) // 1_000_000)
    assert waits == [25, 50, 100, 100, 100]
    assert min(waits) > CFG.slave_stale_ms
    assert link.stats.fails == 5 and link.stats.retries == 4


def test_noise_burst_longer_than_a_frame_is_outlasted():
    clock, bus, link, _ = rig()
    bus.inject(Fault("noise_before", noise=bytes([0x87, 0x10])), Fault("noise_before", noise=bytes([0x87, 0x10])))
    results = [attempt(clock, link, SENSOR_JOB) for _ in range(3)]
    assert [r.ok for r in results] == [False, False, True]
    assert results[-1].reply.to_bytes() == SENSOR_REPLY


def test_config_refuses_a_backoff_the_slave_could_still_be_stale_in():
    with pytest.raises(ValueError, match="retry_backoff_ms 20: must exceed the slave's stale timeout of 20 ms"):
        EdgeConfig.defaults(retry_backoff_ms=20)


# ---- v2 form ------------------------------------------------------------------------------------
SENSOR_REPLY_V2 = to_v2(SENSOR_REPLY)


def test_default_protocol_is_v2():
    assert CFG_V2.protocol == "v2"
    with pytest.raises(ValueError, match="protocol '2017': must be one of v2, 2016"):
        EdgeConfig.defaults(protocol="2017")


def test_v2_request_negotiates_then_reads_a_crc_checked_reply():
    clock, bus, link, _ = rig(cfg=CFG_V2)
    assert not bus.slave.v2
    res = attempt(clock, link, SENSOR_JOB)
    assert res.ok and res.values["lidar"] == 3.85 and res.reply.v2
    assert bus.slave.v2 and link.stats.errors == {"v2_switched": 1}
    assert [(f.direction, f.data) for f in res.frames] == [("mosi", to_v2(bytes.fromhex("09 24"))),
                                                           ("miso", SENSOR_REPLY_V2)]
    assert bus.transfers == 1 and bus.bytes == 1 + 5 + 1 + 12  # garbage, v2 request, ACK slot, v2 reply
    again = attempt(clock, link, SENSOR_JOB)
    assert again.ok and link.stats.errors == {"v2_switched": 1}  # already in v2: plain v2_ack


def test_v2_variable_length_reply_takes_its_length_and_crc_in_a_second_transfer():
    clock, bus, link, motor = rig(FakeMotorUnit(), cfg=CFG_V2)
    motor.debug.extend(["gait ok", ""])
    res = attempt(clock, link, Job.request("debug_string", 0x23))
    assert res.ok and res.values == {"seq": 1, "text": "gait ok"}
    assert bus.transfers == 2 and bus.bytes == 1 + 5 + 1 + 3 + 1 + 7 + 2  # ..., start+type+length, seq, text, CRC


def test_v2_command_is_delivered_and_a_unit_reset_is_seen_and_renegotiated():
    clock, bus, link, motor = rig(FakeMotorUnit(), cfg=CFG_V2)
    walk = messages.walk_frame(1.0, 0.0, 0.0, False)
    assert attempt(clock, link, Job("walk", walk)).ok
    assert attempt(clock, link, Job("keepalive", walk)).ok
    bus.inject(Fault("restart"))
    res = attempt(clock, link, Job("keepalive", walk))
    assert res.ok and bus.slave.v2
    assert link.stats.errors["v2_switched"] == 2  # start, then the reset
    assert motor.walks() == [bytes.fromhex("FF 7F 7F 00")] * 3


@pytest.mark.parametrize("fault,cause", [
    (Fault("refuse"), "fail"),
    (Fault("spi_off"), "no_ack"),
    (Fault("flip_mosi", index=4, bit=7), "fail"),           # the slave's CRC check
    (Fault("flip_miso", index=-1, bit=0), "reply_crc"),     # the reply's CRC byte
    (Fault("flip_miso", index=10, bit=5), "reply_parity"),  # one payload bit: parity sees it first
    (Fault("flip_miso", index=9, bit=5), "reply_bad"),      # the length byte: 39, over the limit
    (Fault("flip_miso", index=7, bit=0), "reply_form"),     # the reply's start byte
])
def test_v2_fault_is_caught_counted_and_the_retry_gets_the_truth(fault, cause):
    clock, bus, link, _ = rig(cfg=CFG_V2)
    assert attempt(clock, link, SENSOR_JOB).ok
    bus.inject(fault)
    bad = attempt(clock, link, SENSOR_JOB)
    assert not bad.ok and bad.cause == cause and bad.values is None
    assert link.stats.errors[cause] == 1
    good = attempt(clock, link, SENSOR_JOB)
    assert good.ok and good.reply.to_bytes() == SENSOR_REPLY_V2


def test_v2_two_flips_the_2016_parity_misses_are_refused_by_the_crc():
    """The incident on MISO: two bits of the reply's payload, so both parity bits still hold."""
    clock, bus, link, _ = rig(cfg=CFG_V2)
    assert attempt(clock, link, SENSOR_JOB).ok
    bus.inject(Fault("flip_miso", index=10, bit=7, more=((12, 7),)))
    bad = attempt(clock, link, SENSOR_JOB)
    assert not bad.ok and bad.cause == "reply_crc" and "CRC-16" in bad.detail
    miso = [f for f in bad.frames if f.direction == "miso"]
    assert miso[0].error.startswith("crc:") and miso[0].message is None


def test_v2_edge_against_a_2016_only_unit_says_so():
    class Old2016Slave(ScriptedSlave):
        def byte(self, mosi, now_ms):  # a 2016 engine: START is a header parity failure
            if self.idle and mosi == 0xE5:
                mosi = 0x85  # same 2016 fate (bad header parity, multi-byte ID), without the v2 path
            return super().byte(mosi, now_ms)
    clock = ManualClock()
    bus = ScriptedBus(Old2016Slave(FakeSensorUnit()), 25_000, clock)
    link = Link("sensor", bus, clock, CFG_V2)
    res = attempt(clock, link, SENSOR_JOB)
    assert not res.ok and res.cause == "fail_2016" and "--protocol 2016" in res.detail
    assert link.stats.fails == 1


def test_2016_edge_against_a_unit_locked_in_v2_says_so():
    clock, bus, link, _ = rig()  # the edge in 2016 form
    assert attempt(clock, Link("sensor", bus, clock, CFG_V2), SENSOR_JOB).ok  # an earlier v2 edge locked it
    res = attempt(clock, link, SENSOR_JOB)
    assert not res.ok and res.cause == "fail_v2" and "until it resets" in res.detail
    bus.inject(Fault("restart"))
    assert attempt(clock, link, SENSOR_JOB).ok  # after a reset the 2016 frames work again


@pytest.mark.parametrize("cfg", [CFG, CFG_V2], ids=["2016", "v2"])
def test_the_engine_planned_every_answer_it_gave_through_every_fault(cfg):
    """The engine answers each byte from a plan made after the byte before and checks it the long
    way (plan_misses): through the fault matrix and both units, never a miss."""
    faults = [Fault("restart"), Fault("refuse"), Fault("spi_off"), Fault("flip_mosi", index=2, bit=4), Fault("flip_mosi", index=1, bit=0),
              Fault("flip_miso", index=-1, bit=0), Fault("noise_before", noise=bytes([0x87, 0x04])),
              Fault("noise_before", noise=bytes([0xE5, 0x87]))]  # restart first: it clears the counters
    for unit, jobs in ((FakeSensorUnit(), [SENSOR_JOB, Job.request("corridor_data", 0x25)]),
                       (FakeMotorUnit(), [Job.request("busy_rotating", 0x03), Job.request("debug_string", 0x23),
                                          Job("walk", messages.walk_frame(1.0, 0.0, 0.01, True))])):
        clock, bus, link, _ = rig(unit, cfg=cfg)
        for fault in faults:
            for job in jobs:
                bus.inject(fault)
                attempt(clock, link, job)
                assert attempt(clock, link, job).ok
        assert bus.slave.frames_ok > 0 and bus.slave.frames_failed > 0
        assert bus.slave.plan_misses == 0
