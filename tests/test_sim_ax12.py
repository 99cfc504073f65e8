"""The AX-12 emulator against the packets of the AX-12 manual, its error bits, status return
levels, timing, motion and the injected faults."""

import pytest

from ax12_vectors import by_name
from hexwire import schemas
from hexwire.sim import ax12

US = 1000  # ns


def ins(name: str) -> bytes:
    """An instruction packet of schemas/vectors/ax12.txt."""
    return by_name("instruction", name).data


def status(name: str) -> bytes:
    """A status packet of schemas/vectors/ax12.txt."""
    return by_name("status", name).data


def bus_of(*ids, position=511, **kw):
    servos = [ax12.Servo(i, position, **kw) for i in ids]
    return ax12.ServoBus(servos, schemas.robot()["ax12"]["baud"]), servos


def only_reply(bus, packet, t_ns=0):
    _, replies = bus.transmit(packet, t_ns)
    assert len(replies) == 1, replies
    return replies[0]


def test_manual_read_internal_temperature_of_id_1():
    bus, _ = bus_of(1)
    start, reply = only_reply(bus, ins("manual_read_temperature_id1"))
    assert reply == status("manual_status_temperature_32_id1")  # 32 degrees C
    # 8 bytes at 1 Mbaud (10 us each), then the return delay: 250 * 2 us by default
    assert start == 8 * 10 * US + 500 * US


def test_manual_ping():
    bus, _ = bus_of(1)
    assert only_reply(bus, ins("manual_ping_id1"))[1] == status("status_ping_ok_id1")


def test_manual_broadcast_set_id_gets_no_answer():
    bus, servos = bus_of(7)
    _, replies = bus.transmit(ins("manual_broadcast_write_id_1"), 0)
    assert replies == [] and servos[0].servo_id == 1


def test_manual_sync_write_sets_goal_and_speed_of_four_servos():
    bus, servos = bus_of(0, 1, 2, 3)
    _, replies = bus.transmit(ins("manual_sync_write_goal_speed_ids_0_3"), 0)
    assert replies == []
    assert [(s.word(30), s.word(32)) for s in servos] == [(0x010, 0x150), (0x220, 0x360), (0x030, 0x170), (0x220, 0x380)]


def test_reg_write_waits_for_action():
    bus, servos = bus_of(1)
    assert only_reply(bus, ins("reg_write_goal_500_id1"))[1] == status("status_ping_ok_id1")
    assert servos[0].word(30) == 511 and servos[0].table[ax12.A_REGISTERED] == 1
    _, replies = bus.transmit(ins("action_broadcast"), 10**6)
    assert replies == [] and servos[0].word(30) == 500 and servos[0].table[ax12.A_REGISTERED] == 0


def test_action_without_reg_write_is_an_instruction_error():
    bus, _ = bus_of(1)
    reply = only_reply(bus, ax12.instruction_packet(1, ax12.ACTION))[1]
    assert reply[4] == ax12.ERR_INSTRUCTION


def test_bad_checksum_answers_checksum_error_and_does_nothing():
    bus, servos = bus_of(1)
    reply = only_reply(bus, ins("bad_checksum_write_goal_512"))[1]
    assert reply == status("status_checksum_error_id1")
    assert servos[0].word(30) == 511


@pytest.mark.parametrize("params, error", [
    (bytes([36, 0, 1]), ax12.ERR_RANGE),          # present position is read-only
    (bytes([30, 0x00, 0x04]), ax12.ERR_RANGE),    # goal 1024 is beyond 1023
    (bytes([16, 3]), ax12.ERR_RANGE),             # status return level is 0..2
    (bytes([49, 0, 0]), ax12.ERR_RANGE),          # past the end of the table
    (bytes([30]), ax12.ERR_INSTRUCTION),          # no data
])
def test_write_errors(params, error):
    bus, servos = bus_of(1)
    reply = only_reply(bus, ax12.instruction_packet(1, ax12.WRITE, params))[1]
    assert reply == ax12.status_packet(1, error)
    assert servos[0].word(30) == 511


def test_goal_outside_angle_limits_is_refused():
    bus, servos = bus_of(1)
    bus.transmit(ax12.instruction_packet(1, ax12.WRITE, bytes([8, 0x00, 0x02])), 0)  # CCW limit 512
    reply = only_reply(bus, ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0x58, 0x02])), 10**6)[1]
    assert reply[4] == ax12.ERR_ANGLE and servos[0].word(30) == 511


def test_read_out_of_table_is_a_range_error():
    bus, _ = bus_of(1)
    assert only_reply(bus, ax12.instruction_packet(1, ax12.READ, bytes([40, 20])))[1] == ax12.status_packet(1, ax12.ERR_RANGE)


@pytest.mark.parametrize("level, answered", [
    (0, {ax12.PING}),
    (1, {ax12.PING, ax12.READ}),
    (2, {ax12.PING, ax12.READ, ax12.WRITE}),
])
def test_status_return_level(level, answered):
    bus, servos = bus_of(1)
    servos[0].table[16] = level
    packets = {ax12.PING: b"", ax12.READ: bytes([36, 2]), ax12.WRITE: bytes([25, 1])}
    got = set()
    for k, (ins, params) in enumerate(packets.items()):
        _, replies = bus.transmit(ax12.instruction_packet(1, ins, params), k * 10**6)
        if replies:
            got.add(ins)
    assert got == answered


def test_return_delay_register():
    bus, servos = bus_of(3)
    bus.transmit(ax12.instruction_packet(3, ax12.WRITE, bytes([5, 10])), 0)  # 20 us
    start, _ = only_reply(bus, ax12.instruction_packet(3, ax12.PING), 10**6)
    assert start == 10**6 + 6 * 10 * US + 20 * US


def test_moving_speed_and_present_position_read_back():
    bus, servos = bus_of(1)
    # speed 200 = 22.2 rpm = 454 units/s with 1023 units over 300 degrees
    write = ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0x00, 0x01, 200, 0]))  # goal 256
    goal_written, _ = bus.transmit(write, 0)
    assert goal_written == len(write) * 10 * US
    rate = 200 * 0.111 / 60 * 360 * 1023 / 300
    read = ax12.instruction_packet(1, ax12.READ, bytes([36, 2]))
    t = goal_written + 100_000_000  # the read completes 0.1 s later
    start, reply = only_reply(bus, read, t - len(read) * 10 * US)
    assert reply[5] | (reply[6] << 8) == round(511 - rate * 0.1)
    _, moving = only_reply(bus, ax12.instruction_packet(1, ax12.READ, bytes([46, 1])), t + 10**6)
    assert moving[5] == 1


def test_reaches_goal_and_stops():
    bus, servos = bus_of(1)
    bus.transmit(ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0x00, 0x01, 100, 0])), 0)
    bus.advance(5 * 10**9)
    s = servos[0]
    assert (s.word(36), s.table[46], s.word(38)) == (256, 0, 0)


def test_speed_zero_is_the_motors_full_speed():
    bus, servos = bus_of(1)
    t0, _ = bus.transmit(ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0x00, 0x00, 0, 0])), 0)
    bus.advance(t0 + 100_000_000)
    full = schemas.robot()["sim"]["ax12"]["no_load_rpm"] / 60 * 360 * 1023 / 300
    assert servos[0].position == pytest.approx(511 - full * 0.1, rel=1e-6)


def test_silent_servo_obeys_but_never_answers():
    bus, servos = bus_of(1, silent=True)
    _, replies = bus.transmit(ax12.instruction_packet(1, ax12.PING), 0)
    assert replies == []
    bus.transmit(ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0, 2])), 10**6)
    assert servos[0].word(30) == 512


def test_two_servos_with_one_id_garble_each_others_answer():
    servos = [ax12.Servo(1, 511), ax12.Servo(1, 300, skew_ns=3 * US)]
    bus = ax12.ServoBus(servos, 1_000_000)
    _, replies = bus.transmit(ax12.instruction_packet(1, ax12.READ, bytes([36, 2])), 0)
    assert len(replies) == 1
    start, data = replies[0]
    clean = ax12.status_packet(1, 0, bytes([0xFF, 0x01]))
    assert data != clean
    # no reader can take it for a good status packet of ID 1
    ok = (len(data) >= 6 and data[:3] == b"\xff\xff\x01" and data[3] + 4 == len(data)
          and ax12.checksum(data[2:-1]) == data[-1])
    assert not ok
    # both obeyed the write to ID 1
    bus.transmit(ax12.instruction_packet(1, ax12.WRITE, bytes([30, 0, 1])), 10**6)
    assert [s.word(30) for s in servos] == [256, 256]


def test_parser_resynchronises_on_garbage_and_split_packets():
    bus, _ = bus_of(1)
    ping = ax12.instruction_packet(1, ax12.PING)
    _, r1 = bus.transmit(b"\x00\x13\xff" + ping[:3], 0)
    assert r1 == []
    _, r2 = bus.transmit(ping[3:], 10**6)
    assert [d for _, d in r2] == [ax12.status_packet(1, 0)]
