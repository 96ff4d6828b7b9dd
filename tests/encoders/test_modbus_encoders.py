"""The Modbus encoder back end against virtual Modbus encoders (pymodbus servers on 127.0.0.1)."""

from __future__ import annotations

import math

import pytest
from encoders_harness import Ellipse, collect, run, wait_fault

from rssr_gateway.acquisition import AcquisitionError, FaultCode
from rssr_gateway.encoders.config import EncoderConfigError
from rssr_gateway.encoders.modbus_config import (
    ModbusEncoderConfig,
    ModbusEncoderLayout,
    ModbusLink,
    ModbusSourceConfig,
)
from rssr_gateway.encoders.modbus_source import ModbusPairSource
from rssr_gateway.encoders.virtual_modbus import SerialLinePair, VirtualModbusEncoderServer

RESOLUTION = 65536


async def _rig(motion: Ellipse, *, resolutions: tuple[int, int] = (RESOLUTION, RESOLUTION),
               layout: ModbusEncoderLayout = ModbusEncoderLayout(), poll_period: float = 0.005):
    server = VirtualModbusEncoderServer(port=0)
    server.add(1, motion.theta1, layout=layout)
    server.add(2, motion.theta2, layout=layout)
    await server.start()
    link = ModbusLink("tcp", "127.0.0.1", server.port, timeout=0.05)
    config = ModbusSourceConfig(
        (ModbusEncoderConfig(link, 1, resolutions[0], layout=layout),
         ModbusEncoderConfig(link, 2, resolutions[1], layout=layout)),
        poll_period=poll_period,
    )
    return server, ModbusPairSource(config)




@pytest.mark.parametrize("word_order", ["ABCD", "CDAB"])
def test_interpolated_pairs_are_consistent_and_skew_is_reported(word_order: str) -> None:
    motion = Ellipse(period=8.0)  # up to 0.8 rad/s
    layout = ModbusEncoderLayout(function="holding", word_order=word_order)  # type: ignore[arg-type]

    async def scenario():  # type: ignore[no-untyped-def]
        server, source = await _rig(motion, layout=layout)
        await source.start()
        try:
            pairs = await collect(source, 1.0)
            return pairs, source.skew_statistics(), source.health()
        finally:
            await source.stop()
            await server.stop()

    pairs, skew, health = run(scenario())
    assert len(pairs) > 50 and health.fault == FaultCode.NONE
    # Each sample was taken somewhere inside its round trip: the pair is consistent up to the
    # motion over half the longest round trip, on top of quantization.
    q = 2 * math.pi / RESOLUTION
    speed = 2 * math.pi / motion.period
    for p in pairs:
        f = p.theta1**2 + p.theta2**2 - 1
        bound = 2 * (abs(p.theta1) + abs(p.theta2)) * (q / 2 + speed * skew.round_trip_max / 2) + 1e-9
        assert abs(f) <= bound
    assert 0 < skew.skew_mean <= skew.skew_max <= 3 * 0.005
    print(f"Modbus TCP skew mean {1e3 * skew.skew_mean:.2f} ms, max {1e3 * skew.skew_max:.2f} ms, "
          f"round trip mean {1e3 * skew.round_trip_mean:.2f} ms")


def test_resolution_disagreeing_with_the_device_fails_start() -> None:
    async def scenario() -> None:
        server, source = await _rig(Ellipse(), resolutions=(RESOLUTION, 8192))
        try:
            with pytest.raises(AcquisitionError) as info:
                await source.start()
            assert info.value.fault == FaultCode.ENCODER2_CONFIG and "65536" in str(info.value)
        finally:
            await server.stop()

    run(scenario())


def test_silent_encoder_stuck_encoder_and_link_down() -> None:
    async def scenario() -> None:
        server, source = await _rig(Ellipse(period=1.0))
        await source.start()
        try:
            await collect(source, 0.3)
            server.encoders[0].unplugged = True
            await wait_fault(source, FaultCode.ENCODER1_LOST)
            server.encoders[0].unplugged = False
            await wait_fault(source, FaultCode.NONE)
            server.encoders[1].stick()
            await wait_fault(source, FaultCode.ENCODER2_STUCK)
            server.encoders[1].unstick()
            await wait_fault(source, FaultCode.NONE)
            await server.stop()
            await wait_fault(source, FaultCode.BUS_OFF)
        finally:
            await source.stop()
            await server.stop()

    run(scenario())


def test_bad_modbus_configuration_is_refused() -> None:
    with pytest.raises(EncoderConfigError):
        ModbusLink("tcp", "localhost")  # an address, not a name: no resolver surprises
    with pytest.raises(EncoderConfigError):
        ModbusLink("rtu")
    link = ModbusLink()
    with pytest.raises(EncoderConfigError):
        ModbusSourceConfig((ModbusEncoderConfig(link, 1), ModbusEncoderConfig(link, 1)))
    with pytest.raises(EncoderConfigError):
        ModbusEncoderLayout(word_order="BADC")  # type: ignore[arg-type]




def test_rtu_over_a_serial_line() -> None:
    # Two pseudo-terminals joined as one line (pseudo-terminals refuse even parity: N here).
    line = SerialLinePair()
    motion = Ellipse(period=8.0)

    async def scenario():  # type: ignore[no-untyped-def]
        server = VirtualModbusEncoderServer(serial_port=line.ends[0], baudrate=19200, parity="N")
        server.add(1, motion.theta1)
        server.add(2, motion.theta2)
        await server.start()
        link = ModbusLink("rtu", serial_port=line.ends[1], baudrate=19200, parity="N", timeout=0.1)
        source = ModbusPairSource(ModbusSourceConfig((ModbusEncoderConfig(link, 1), ModbusEncoderConfig(link, 2)),
                                                     poll_period=0.01))
        await source.start()
        try:
            return await collect(source, 0.8), source.health()
        finally:
            await source.stop()
            await server.stop()

    try:
        pairs, health = run(scenario())
    finally:
        line.close()
    assert len(pairs) > 30 and health.fault == FaultCode.NONE
    assert all(abs(p.theta1**2 + p.theta2**2 - 1) < 0.01 for p in pairs)


def test_configuration_from_a_toml_table() -> None:
    from rssr_gateway.encoders.modbus_config import modbus_config_from_mapping

    config = modbus_config_from_mapping({
        "poll_period": 0.01,
        "link": {"kind": "tcp", "host": "127.0.0.1", "port": 5021},
        "encoder": [{"unit_id": 1, "resolution": 8192},
                    {"unit_id": 2, "direction": -1, "layout": {"word_order": "CDAB"}}],
        "supervision": {"watchdog": 0.1},
    })
    assert config.encoders[0].link == config.encoders[1].link == ModbusLink("tcp", "127.0.0.1", 5021)
    assert config.encoders[0].resolution == 8192 and config.encoders[1].layout.word_order == "CDAB"
    assert config.supervision.watchdog == 0.1 and config.poll_period == 0.01
    with pytest.raises(EncoderConfigError, match="unknown key"):
        modbus_config_from_mapping({"encoder": [{"unit_id": 1, "unit": 3}, {"unit_id": 2}]})
    with pytest.raises(EncoderConfigError, match=r"two \[\[acquisition.encoder\]\] tables"):
        modbus_config_from_mapping({"encoder": [{"unit_id": 1}]})
