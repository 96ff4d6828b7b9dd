"""Configuration of the Modbus encoder back end: links (TCP or RTU), register layout, encoders."""

from __future__ import annotations

import ipaddress
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from rssr_gateway.encoders.config import (
    EncoderConfigError,
    SupervisionConfig,
    _require,
    counts_to_angle,
    supervision_from_mapping,
)


@dataclass(frozen=True, slots=True)
class ModbusEncoderLayout:
    """Where a Modbus absolute encoder keeps its values (32-bit values in two registers).

    The defaults are the layout of the project's virtual Modbus encoders; most industrial Modbus
    encoders differ only in the addresses, which the integrator sets from the device manual.
    """

    position_address: int = 0  # position value, unsigned 32 bit
    resolution_address: int | None = 2  # measuring units per revolution; None = not readable
    range_address: int | None = 4  # total measuring range
    function: Literal["input", "holding"] = "input"  # FC 4 or FC 3
    word_order: Literal["ABCD", "CDAB"] = "ABCD"  # ABCD: high word first

    def __post_init__(self) -> None:
        for name in ("position_address", "resolution_address", "range_address"):
            value = getattr(self, name)
            _require(value is None or 0 <= value <= 65534, f"{name} must be 0..65534, got {value}")
        _require(self.function in ("input", "holding"), f"function must be input or holding, got {self.function!r}")
        _require(self.word_order in ("ABCD", "CDAB"), f"word_order must be ABCD or CDAB, got {self.word_order!r}")

    def decode(self, registers: list[int]) -> int:
        high, low = registers if self.word_order == "ABCD" else reversed(registers)
        return (high << 16) | low

    def encode(self, value: int) -> tuple[int, int]:
        high, low = (value >> 16) & 0xFFFF, value & 0xFFFF
        return (high, low) if self.word_order == "ABCD" else (low, high)


@dataclass(frozen=True, slots=True)
class ModbusLink:
    """A Modbus TCP connection or an RTU serial line (shared by the encoders on it)."""

    kind: Literal["tcp", "rtu"] = "tcp"
    host: str = "127.0.0.1"  # tcp
    port: int = 502  # tcp
    serial_port: str = ""  # rtu, e.g. /dev/ttyUSB0
    baudrate: int = 19200  # rtu
    parity: Literal["N", "E", "O"] = "E"  # rtu (Modbus default: even)
    timeout: float = 0.05  # s per request

    def __post_init__(self) -> None:
        _require(self.kind in ("tcp", "rtu"), f"kind must be tcp or rtu, got {self.kind!r}")
        if self.kind == "tcp":
            try:
                ipaddress.ip_address(self.host)
            except ValueError as exc:
                raise EncoderConfigError(f"host must be an IP address, got {self.host!r}") from exc
            _require(1 <= self.port <= 65535, f"port must be 1..65535, got {self.port}")
        else:
            _require(bool(self.serial_port), "an rtu link needs serial_port")
            _require(self.baudrate > 0, f"baudrate must be positive, got {self.baudrate}")
            _require(self.parity in ("N", "E", "O"), f"parity must be N, E or O, got {self.parity!r}")
        _require(math.isfinite(self.timeout) and self.timeout > 0, "timeout must be positive")


@dataclass(frozen=True, slots=True)
class ModbusEncoderConfig:
    """One joint's Modbus encoder and how its counts become radians."""

    link: ModbusLink
    unit_id: int
    resolution: int = 65536
    total_range: int | None = None
    direction: int = 1  # applied here: -1 when counts grow against the joint's positive sense
    zero: float = 0.0  # rad, joint angle at count 0
    layout: ModbusEncoderLayout = field(default_factory=ModbusEncoderLayout)

    def __post_init__(self) -> None:
        _require(1 <= self.unit_id <= 247, f"unit_id must be 1..247, got {self.unit_id}")
        _require(1 <= self.resolution <= 2**31, f"resolution must be 1..2^31, got {self.resolution}")
        _require(self.measuring_range % self.resolution == 0, "total_range must be whole revolutions")
        _require(self.direction in (1, -1), f"direction must be +1 or -1, got {self.direction}")
        _require(math.isfinite(self.zero), "zero must be finite")

    @property
    def measuring_range(self) -> int:
        return self.resolution if self.total_range is None else self.total_range

    def counts_to_angle(self, counts: float) -> float:
        """Joint angle in (-pi, pi]: the centre of the step, with direction and zero applied."""
        return counts_to_angle(counts, self.resolution, self.zero, self.direction)


MODBUS_WATCHDOG = 0.06  # s, the Modbus back end's default watchdog (CANopen's is 0.05 s)


@dataclass(frozen=True, slots=True)
class ModbusSourceConfig:
    """Both encoders, the polling period and the supervision."""

    encoders: tuple[ModbusEncoderConfig, ModbusEncoderConfig]
    poll_period: float = 0.005  # s between polls of the same encoder
    max_gap: float | None = None  # s between the bracketing samples of an interpolation; None = 3 periods
    supervision: SupervisionConfig = field(default_factory=lambda: SupervisionConfig(watchdog=MODBUS_WATCHDOG))

    def __post_init__(self) -> None:
        if isinstance(self.supervision, Mapping):  # a TOML table: its keys over this back end's defaults
            object.__setattr__(self, "supervision",
                               supervision_from_mapping({"watchdog": MODBUS_WATCHDOG, **self.supervision}))
        _require(len(self.encoders) == 2, "exactly two encoders (joint 1, joint 2)")
        a, b = self.encoders
        _require(not (a.link == b.link and a.unit_id == b.unit_id), "the two encoders need distinct unit ids on one link")
        _require(1e-3 <= self.poll_period <= 1.0, f"poll_period must be 1 ms..1 s, got {self.poll_period}")
        _require(self.max_gap is None or self.max_gap > 0, "max_gap must be positive")

    @property
    def effective_max_gap(self) -> float:
        return 3 * self.poll_period if self.max_gap is None else self.max_gap


def _table(cls: type, where: str, table: object) -> object:
    if not isinstance(table, Mapping):
        raise EncoderConfigError(f"{where}: expected a table")
    known = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    unknown = sorted(set(table) - known)
    _require(not unknown, f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    try:
        return cls(**table)
    except (TypeError, ValueError) as exc:  # EncoderConfigError is a ValueError
        raise EncoderConfigError(f"{where}: {exc}") from exc


def modbus_config_from_mapping(table: Mapping[str, object]) -> ModbusSourceConfig:
    """A ModbusSourceConfig from the ``[acquisition]`` table of cell.toml (without its ``type``):
    ``link`` (shared by both encoders unless an encoder has its own), ``encoder`` (two tables:
    joint 1, joint 2, each with an optional ``layout`` and ``link``), ``supervision``, and the
    other keys of ModbusSourceConfig. Errors name the TOML table of the offending key."""
    options = {k: v for k, v in table.items() if k not in ("link", "encoder")}
    encoders = table.get("encoder")
    if not isinstance(encoders, list) or len(encoders) != 2:
        raise EncoderConfigError("[acquisition]: needs exactly two [[acquisition.encoder]] tables "
                                 "(joint 1, then joint 2)")
    shared = table.get("link", {})
    built = []
    for number, entry in enumerate(encoders, start=1):
        where = f"[[acquisition.encoder]] #{number}"
        if not isinstance(entry, Mapping):
            raise EncoderConfigError(f"{where}: expected a table")
        fields_ = dict(entry)
        link_where = f"{where} link" if "link" in fields_ else "[acquisition.link]"
        fields_["link"] = _table(ModbusLink, link_where, fields_.get("link", shared))
        if "layout" in fields_:
            fields_["layout"] = _table(ModbusEncoderLayout, f"{where} layout", fields_["layout"])
        built.append(_table(ModbusEncoderConfig, where, fields_))
    return _table(ModbusSourceConfig, "[acquisition]", {**options, "encoders": tuple(built)})  # type: ignore[return-value]
