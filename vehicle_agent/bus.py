"""Open a car's CAN bus from configuration only, so one code path serves every car.

Resolution, first match wins: explicit interface/channel arguments; python-can's own
configuration for the context `CAR<id>` (environment `CAN_INTERFACE_CAR7`, `CAN_CHANNEL_CAR7`,
`CAN_BITRATE_CAR7`, or a `[CAR7]` section of can.conf); otherwise the emulated loopback bus
`minicity` on channel `car<id>`. On a real car that is `socketcan` on `can0` at 500 kbit/s.
"""

from __future__ import annotations

import can

from minicity.errors import InputError
from schemas import canframes as cf

VESC_BITRATE = 500_000  # [bit/s]


def context(car: str) -> str:
    return f"CAR{car}".upper()


def open_car_bus(car: str, interface: str | None = None, channel: str | None = None) -> can.BusABC:
    """The car's bus; InputError (one clear line) if it cannot be opened, or if the DBC its
    frames are coded with cannot serve — checked first, so nothing is half-started."""
    try:
        cf.database()
    except cf.DbcError as exc:
        raise InputError(exc.path, "", exc.reason) from None
    ctx = context(car)
    kwargs: dict[str, object] = {}
    if interface:
        kwargs["interface"] = interface
    if channel:
        kwargs["channel"] = channel
    try:
        configured = can.util.load_config(config=dict(kwargs), context=ctx)
    except can.CanInterfaceNotImplementedError:
        configured = {}
    if "interface" not in configured:
        kwargs = {"interface": "minicity", "channel": channel or f"car{car}"}
    elif "channel" not in configured and not channel:
        kwargs["channel"] = f"car{car}"
    where = f"{kwargs.get('interface', configured.get('interface'))}:" \
            f"{kwargs.get('channel', configured.get('channel'))}"
    try:
        return can.Bus(config_context=ctx, **kwargs)  # type: ignore[arg-type]
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise InputError(f"car {car} CAN bus", where, f"cannot open: {exc}") from None
