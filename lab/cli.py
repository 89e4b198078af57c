"""The `minicity` command: one subcommand per process kind or tool.

Each subcommand lives in its own module that defines `configure(parser)` and `run(args) -> int`;
modules are imported only when their subcommand runs, so `minicity --help` stays fast and a
process loads only what it uses.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from typing import NoReturn

from minicity.arguments import text
from minicity.errors import InputError
from minicity.extras import MissingExtraError, missing_extra, require

# name → (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("lab.demo", "run a short live demo: router, publishers, recorder, replay check"),
    "router": ("minicity.router", "run a Zenoh router for multi-machine labs"),
    "record": ("minicity.recorder", "record every key under the prefix to MCAP"),
    "replay": ("minicity.replay", "republish an MCAP recording with its original timing"),
    "export": ("minicity.export_cli", "a run's log in other formats: csv"),
    "faults": ("minicity.faults_cli", "set, clear and show fault-injection rules at runtime"),
    "alive": ("minicity.alive_cli", "list the processes alive on the link"),
    "probe": ("minicity.probe", "send or receive test traffic and report link quality"),
    "bench": ("lab.bench", "benchmarks that print JSON"),
    "emulator": ("vehicle_agent.emulator_cli", "one virtual car's hardware: motor, servo, body"),
    "agent": ("vehicle_agent.agent_cli", "a car's onboard agent: tracking, watchdogs, CAN"),
    "mainframe": ("mainframe.mainframe_cli", "the mainframe: CAV threads, coordinators, safety"),
    "run": ("lab.runner", "run a scenario end to end (hil: every part a process; sim)"),
    "campaign": ("lab.campaign", "a fault campaign: a scenario over a delay × loss grid"),
    "compare": ("lab.compare", "two runs of a scenario side by side: ego cars along their path"),
    "soak": ("lab.soak.cli", "a soak: cars lapping for minutes or hours under changing faults"),
    "secure": ("lab.security", "credentials and access control for a lab's processes"),
    "deploy": ("lab.deploy", "a run over several hosts: their commands, or run in netns"),
    "plan": ("mainframe.plan_cli", "plan minimal exit times for requests in a JSONL file"),
    "map": ("mainframe.map_cli", "inspect and draw road maps"),
    "route": ("mainframe.route_cli", "the cheapest route between two segments of a map"),
    "mocap": ("mocap_bridge.cli", "motion-capture bridge: emulated, real (motioncapture) or mixed"),
    "drone-emulator": ("drones.emulator.cli", "one virtual drone: autopilot, body"),
    "aerial-agent": ("drones.agent.cli", "a drone's agent: Zenoh commands ↔ MAVLink"),
    "drive": ("driver_station.drive_cli", "a driver station: a person or a scripted human drives"),
    "session": ("driver_station.session_cli", "driving sessions: report FILE (summary and plot)"),
    "ros2-bridge": ("ros_bridge.cli", "minicity as a ROS 2 node on rmw_zenoh's wire"),
    "view": ("viewer.cli", "watch a run live in Foxglove: a WebSocket server of every key"),
}

# command → the extra its role installs, checked before its module is imported; a command not
# named here says which extra a module it reaches belongs to (minicity.extras)
NEEDS: dict[str, str] = {
    "run": "mainframe", "campaign": "mainframe", "soak": "mainframe", "mainframe": "mainframe",
    "plan": "mainframe", "compare": "plots", "drone-emulator": "drone", "aerial-agent": "drone",
    "drive": "station", "session": "station", "ros2-bridge": "ros2", "view": "view",
}


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the argument and the reason."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def add_commands(
    parser: argparse.ArgumentParser,
    table: dict[str, tuple[str, str]],
    argv: list[str],
    dest: str,
    each: Callable[[argparse.ArgumentParser], None] | None = None,
) -> None:
    """Add one subparser per table entry; import and configure only the one argv names.

    A module with its own `COMMANDS` table (e.g. `lab.bench`) nests another level; its
    `configure_each(parser)`, if any, adds the options every command of that table shares.
    """
    sub = parser.add_subparsers(dest=dest, metavar=dest.upper(), parser_class=OneLineParser)
    sub.required = True
    positional = [i for i, a in enumerate(argv) if not a.startswith("-")]
    chosen = argv[positional[0]] if positional else None
    for name, (module_name, help_text) in table.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if each is not None:
            each(p)
        if name != chosen:
            continue
        module = importlib.import_module(module_name)
        if hasattr(module, "COMMANDS"):
            add_commands(
                p, module.COMMANDS, argv[positional[0] + 1 :], f"{dest}_{name}",
                getattr(module, "configure_each", None),
            )
        else:
            module.configure(p)
            p.set_defaults(_run=module.run)
        typed(p)


def typed(parser: argparse.ArgumentParser) -> None:
    """Give every option that takes a string and names no type `text`: an empty value or
    control characters are refused while parsing, as a number out of range is."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                typed(sub)
        elif action.nargs != 0 and action.type is None:
            action.type = text


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """Build the parser, configuring only the subcommand named in argv (lazy imports)."""
    parser = OneLineParser(prog="minicity", description=__doc__.splitlines()[0])
    add_commands(parser, COMMANDS, argv, dest="command")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = next((a for a in argv if not a.startswith("-")), "")
    try:
        if command in NEEDS:
            require(NEEDS[command])
        parser = build_parser(argv)
    except (MissingExtraError, ModuleNotFoundError) as exc:  # the command's role is not installed
        return _missing(exc, command)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (said in one line), or --help
        return int(exc.code or 0)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"minicity {args.command}: error: {exc}\n")
        return 2
    except (MissingExtraError, ModuleNotFoundError) as exc:  # reached a module of an extra
        return _missing(exc, args.command)
    except KeyboardInterrupt:
        return 130


def _missing(exc: MissingExtraError | ModuleNotFoundError, command: str) -> int:
    """Say which extra installs the missing module, exit 2; re-raise a broken install."""
    missing = exc if isinstance(exc, MissingExtraError) else missing_extra(exc)
    if missing is None:
        raise exc
    sys.stderr.write(f"minicity {command}: error: {missing}\n")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
