"""`minicity drive --car 7 --station st1 --map MAP`: a driver station, as its own process.

A person drives one car with an SDL joystick (wheel + pedals, gamepad; `--mapping FILE`,
`--calibrate` to make one) or the keyboard; `--input script` puts the scripted human driver
(`driver_station.human`) in the seat instead, for experiments with human-like cars and no
person (`--headless`: no window). Commands go to the car's agent at `--rate` (50 Hz) on
`vehicle/<car>/manual`; the agent must run with `--station <this station's id>`. Each drive is
a session recorded to `--session-out` (MCAP; `minicity session report FILE` summarises it).
The process prints one JSON line when ready and one when it ends.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from contextlib import ExitStack
from pathlib import Path
from types import ModuleType
from typing import Any

from driver_station.devices import JoystickInput, KeyboardInput, load_pygame, open_window
from driver_station.human import REACTION_RANGE, STEER_DELAY_RANGE, HumanParams
from driver_station.mapping import DEFAULT_MAPPING, Mapping, load_mapping
from driver_station.recorded import load_profile
from driver_station.script import ScriptedSeat
from driver_station.sdl_virtual import TimelinePlayer, load_timeline
from driver_station.sessionlog import SessionLog
from driver_station.shell import CalibrationFailedError, Options, StationShell
from mainframe.idm import TESTBED, IdmParams
from mainframe.mapfile import load_map
from mainframe.roadmap import RoadMap
from minicity.arguments import Integer, Real, out_file
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Link
from minicity.shell import setup_logging, stop_event

log = logging.getLogger("minicity.station")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--car", required=True, help="the car this station drives (e.g. 7)")
    parser.add_argument("--station", required=True,
                        help="this station's id: the car's agent runs with --station ID")
    parser.add_argument("--map", required=True, help="map name or file")
    parser.add_argument("--input", choices=["joystick", "keyboard", "script"],
                        default="joystick", help="the driver (default: the first joystick)")
    parser.add_argument("--mapping", metavar="FILE",
                        help="axis/button mapping (YAML); with --calibrate, where to write it")
    parser.add_argument("--calibrate", action="store_true",
                        help="calibrate the joystick first and write --mapping FILE")
    parser.add_argument("--driver-alias", default="anonymous", metavar="NAME",
                        help="the driver's alias in the session record")
    parser.add_argument("--scenario", metavar="NAME", help="scenario label")
    parser.add_argument("--session-out", type=out_file, metavar="FILE.mcap",
                        help="session file (default sessions/<time>-<station>-car<car>.mcap)")
    parser.add_argument("--headless", action="store_true",
                        help="no window (SDL's dummy video driver); joysticks still work")
    parser.add_argument("--screenshot", type=out_file, metavar="FILE.png",
                        help="where F12 (or the mapped button) saves the view; at the end "
                             "if the driver took none")
    parser.add_argument("--body", help="the car's mocap body (default car<car>)")
    parser.add_argument("--rate", type=Real(1, 1000), default=50.0, help="command rate [Hz]")
    parser.add_argument("--duration", type=Real(above=0), metavar="S",
                        help="end the session after S s")
    parser.add_argument("--take-over", action="store_true",
                        help="request manual mode at once (the scripted driver always does)")
    parser.add_argument("--virtual-joystick", metavar="TIMELINE",
                        help="attach SDL's virtual joystick, moved by TIMELINE (YAML)")
    g = parser.add_argument_group("scripted human driver (--input script)")
    g.add_argument("--path", help="path of the map to follow (default: matched from the pose)")
    g.add_argument("--seed", type=Integer(0), default=0, help="draws reaction and steering delays, "
                   "seeds the estimation noise")
    g.add_argument("--v0", type=Real(above=0, hi=5),
                   help=f"desired speed [m/s] (default {TESTBED.v0})")
    g.add_argument("--reaction-s", type=Real(0, 10),
                   help=f"reaction time [s] (default: drawn in {REACTION_RANGE})")
    g.add_argument("--steer-delay-s", type=Real(0, 10),
                   help=f"steering delay [s] (default: drawn in {STEER_DELAY_RANGE})")
    g.add_argument("--speed-noise", type=Real(0, 1),
                   help="relative error σ_v of its own speed estimate (default 0.03)")
    g.add_argument("--gap-noise", type=Real(0, 2),
                   help="relative error V_s of its gap estimate (default 0.1)")
    g.add_argument("--gap-accept-s", type=Real(0, 10),
                   help="critical gap [s] at a yield or stop sign (default 2)")
    g.add_argument("--give-way-to", metavar="CARS",
                   help="the other human-driven cars, comma-separated: given way to at "
                        "conflict points (driver_station/right_of_way.py)")
    g.add_argument("--replay", metavar="SESSION.mcap",
                   help="drive the speed a person asked for in this recorded session "
                        "(driver_station/recorded.py), keeping lane and distance as scripted")
    g.add_argument("--start-s", type=Real(), metavar="S",
                   help="wait for the runner's start; drive from its epoch + S s, holding the "
                        "car braked (in manual mode) until then; end with the run")
    add_link_args(parser)


def _check_args(args: argparse.Namespace) -> None:
    def bad(flag: str, reason: str) -> InputError:
        return InputError(flag, "", reason)

    if not 10.0 <= args.rate <= 200.0:
        raise bad("--rate", f"must be within 10–200 Hz, got {args.rate}")
    if args.duration is not None and not args.duration > 0:
        raise bad("--duration", f"must be positive, got {args.duration}")
    if args.calibrate and (args.input != "joystick" or not args.mapping):
        raise bad("--calibrate", "needs --input joystick and --mapping FILE to write")
    if args.virtual_joystick and args.input != "joystick":
        raise bad("--virtual-joystick", "needs --input joystick")
    script_only = ("path", "v0", "reaction_s", "steer_delay_s", "speed_noise", "gap_noise",
                   "gap_accept_s", "give_way_to", "replay", "start_s")
    if args.input != "script":
        for name in script_only:
            if getattr(args, name) is not None:
                raise bad("--" + name.replace("_", "-"), "only with --input script")
    if args.v0 is not None and not 0.0 < args.v0 <= 1.0:
        raise bad("--v0", f"must be within (0, 1] m/s, got {args.v0}")
    if args.reaction_s is not None and not 0.0 < args.reaction_s <= 3.0:
        raise bad("--reaction-s", f"must be within (0, 3] s, got {args.reaction_s}")
    if args.steer_delay_s is not None and not 0.0 <= args.steer_delay_s <= 1.0:
        raise bad("--steer-delay-s", f"must be within [0, 1] s, got {args.steer_delay_s}")


def _mapping(args: argparse.Namespace) -> tuple[Mapping, str]:
    if args.mapping and not args.calibrate:
        return load_mapping(args.mapping), args.mapping
    if args.mapping and args.calibrate and Path(args.mapping).exists():
        return load_mapping(args.mapping), args.mapping  # its buttons and limits are kept
    return DEFAULT_MAPPING, "default mapping"


def _script(args: argparse.Namespace, road: RoadMap) -> ScriptedSeat | None:
    if args.input != "script":
        return None
    fixed: dict[str, float | IdmParams] = {}
    if args.reaction_s is not None:
        fixed["reaction_s"] = args.reaction_s
    if args.steer_delay_s is not None:
        fixed["steer_delay_s"] = args.steer_delay_s
    if args.speed_noise is not None:
        fixed["speed_noise"] = args.speed_noise
    if args.gap_noise is not None:
        fixed["gap_noise"] = args.gap_noise
    if args.gap_accept_s is not None:
        fixed["gap_accept_s"] = args.gap_accept_s
    if args.v0 is not None:
        fixed["idm"] = IdmParams(v0=args.v0)
    replay = load_profile(args.replay) if args.replay else None
    among = frozenset(c.strip() for c in (args.give_way_to or "").split(",") if c.strip())
    return ScriptedSeat(road, HumanParams.draw(args.seed, **fixed), args.seed,
                        args.body or f"car{args.car}", args.path, args.start_s, replay=replay,
                        give_way_to=among)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    _check_args(args)
    road = load_map(args.map)
    if args.path is not None and args.path not in road.paths:
        raise InputError("--path", "", f"no path {args.path!r} in map {road.name} "
                         f"(has {', '.join(road.paths)})")
    mapping, mapping_source = _mapping(args)
    script = _script(args, road)
    window = not args.headless or args.screenshot is not None
    pygame = None
    player = None
    device: JoystickInput | KeyboardInput | None = None
    if args.input != "script" or window:
        pygame = load_pygame(args.headless)
    try:
        if pygame is not None and args.virtual_joystick:
            player = TimelinePlayer(load_timeline(args.virtual_joystick))
            pygame.event.pump()  # SDL announces the new device
        if pygame is not None and args.input == "joystick":
            device = JoystickInput(pygame, mapping, mapping_source)
        elif pygame is not None and args.input == "keyboard":
            device = KeyboardInput(pygame)
        screen = open_window(pygame, f"minicity station {args.station}: car {args.car}") \
            if pygame is not None and window else None
        return _drive(args, road, mapping, script, pygame, screen, device, player)
    finally:
        if player is not None:
            player.close()
        if pygame is not None:
            pygame.quit()


def _session(args: argparse.Namespace, road: RoadMap, script: ScriptedSeat | None
             ) -> tuple[Path, dict[str, str], Options]:
    """Where the session goes, what it records about itself, and the shell's options."""
    body = args.body or f"car{args.car}"
    out = Path(args.session_out or
               f"sessions/{time.strftime('%Y%m%d-%H%M%S')}-{args.station}-car{args.car}.mcap")
    info = {"car": args.car, "station": args.station, "body": body,
            "driver": args.driver_alias, "scenario": args.scenario or "", "map": road.source,
            "input": args.input}
    if script is not None:
        info.update({"seed": str(script.seed), "path": script.path or "",
                     "reaction_s": str(script.params.reaction_s),
                     "steer_delay_s": str(script.params.steer_delay_s),
                     "v0": str(script.params.idm.v0)})
    opts = Options(car=args.car, station=args.station, body=body, input=args.input,
                   driver=args.driver_alias, scenario=args.scenario or "", rate_hz=args.rate,
                   duration_s=args.duration, take_over=args.take_over, start_s=args.start_s,
                   screenshot=Path(args.screenshot) if args.screenshot else None,
                   render_hz=25.0 if not args.headless else 2.0)
    return out, info, opts


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> StationShell:
    """The scripted human at a headless station, on the host's clock (sim)."""
    _check_args(args)
    if args.input != "script" or not args.headless or args.screenshot:
        raise InputError("--input", "", "on a virtual clock only the scripted driver drives, "
                         "headless (a person or a window needs the wall clock)")
    road = load_map(args.map)
    if args.path is not None and args.path not in road.paths:
        raise InputError("--path", "", f"no path {args.path!r} in map {road.name}")
    script = _script(args, road)
    out, info, opts = _session(args, road, script)
    link = stack.enter_context(host.link(link_config(args), "station", args.station))
    session = SessionLog(out, link.keys, info, link.clock.now_ns)
    shell = StationShell(opts, link, road, session, None, None, None, DEFAULT_MAPPING, script)
    stack.callback(lambda: session.finish({"commands": str(shell.core.commands),
                                           **({"path": script.path} if script and script.path
                                              else {})}))
    link.ready()
    shell.start()
    stack.callback(shell.halt)
    return shell


def _drive(args: argparse.Namespace, road: RoadMap, mapping: Mapping, script: ScriptedSeat | None,
           pygame: ModuleType | None, screen: Any,
           device: JoystickInput | KeyboardInput | None, player: TimelinePlayer | None) -> int:
    out, info, opts = _session(args, road, script)
    stop = stop_event()
    started = time.time()
    with Link(link_config(args), "station", args.station) as link:
        session = SessionLog(out, link.keys, info)
        shell: StationShell | None = None
        try:
            shell = StationShell(opts, link, road, session, pygame, screen, device, mapping,
                                 script, Path(args.mapping) if args.calibrate else None, player)
            link.ready()
            log.info("station %s: car %s, %s input, session %s", args.station, args.car,
                     args.input, out)
            try:
                shell.run(stop)
            except CalibrationFailedError as exc:
                print(f"minicity drive: calibration failed: {exc}", file=sys.stderr, flush=True)
                return 2
            if opts.screenshot is not None and not shell.screenshots:
                shell.save_screenshot(opts.screenshot)
        finally:
            extra = {"commands": str(shell.core.commands if shell else 0)}
            if script is not None and script.path:
                extra["path"] = script.path  # perhaps matched from the car's pose
            session.finish(extra)
        assert shell is not None
        print(json.dumps({"station": args.station, "car": args.car, "session": str(out),
                          "commands": shell.core.commands,
                          "duration_s": round(time.time() - started, 3),
                          "bad_inputs": shell.bad_inputs()}), flush=True)
    return 0
