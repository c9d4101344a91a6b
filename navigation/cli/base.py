"""``mailbot base ...``: the mBase-MR5 base: simulated board, status, driving, capture replay."""

import argparse
import math
import signal
import sys
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING

from navigation.cli._common import emit, print_json
from navigation.errors import UsageError

if TYPE_CHECKING:
    from mbase_driver import MBase

__all__ = ["add_parsers", "wait_at_rest"]


def _config(args: argparse.Namespace):
    cfg = args.config_data.base
    if getattr(args, "port", None):
        cfg = replace(cfg, port=args.port)
    if getattr(args, "capture", None):
        cfg = replace(cfg, capture=str(args.capture))
    return cfg


def _state(base: "MBase") -> dict:
    odo, wheels, battery, ir = base.odometry(), base.wheel_speeds(), base.battery(), base.ir()
    return {
        "odometry": None
        if odo is None
        else {
            "x_m": odo.x_m,
            "y_m": odo.y_m,
            "yaw_rad": odo.yaw_rad,
            "yaw_deg": odo.yaw_deg,
        },
        "wheels": None
        if wheels is None
        else {
            "left_m_s": wheels.left_m_s,
            "right_m_s": wheels.right_m_s,
            "yaw_rate_rad_s": wheels.yaw_rate_rad_s,
        },
        "battery_v": None if battery is None else battery.volts,
        "ir": None
        if ir is None
        else {
            "analog_v": list(ir.analog_v),
            "obstacle": ir.obstacle,
            "digital": list(ir.digital_obstacle),
        },
        "link": asdict(base.stats()),
    }


def _line(state: dict) -> str:
    o = state["odometry"] or {}
    ir = state["ir"]
    link = state["link"]
    return (
        f"x {o.get('x_m', math.nan):7.3f} m  y {o.get('y_m', math.nan):7.3f} m  "
        f"yaw {o.get('yaw_deg', math.nan):7.1f} deg  "
        f"battery {state['battery_v'] or math.nan:5.2f} V  "
        f"IR {'obstacle' if ir and ir['obstacle'] else 'clear'}  "
        f"frames {link['frames_received']} in / {link['frames_sent']} out, "
        f"{link['bad_checksum']} bad, link {'up' if link['link_up'] else 'DOWN'}"
    )


def _status(args: argparse.Namespace) -> int:
    from mbase_driver import MBase

    with MBase.open(config=_config(args), sim_config=args.config_data.sim_board) as base:
        end = time.monotonic() + args.seconds
        while True:
            state = _state(base)
            if not args.json:
                print(_line(state), flush=True)
            if time.monotonic() >= end:
                break
            time.sleep(min(args.interval, max(0.0, end - time.monotonic())))
        if args.json:
            print_json({"port": base.url, **_state(base)})
    return 0


# how long `base drive` waits after its STOP for a report of wheels at rest before it reports
# the state anyway (a real base decelerates; the simulated one stops within a report or two)
_AT_REST_WAIT_S = 2.0


def wait_at_rest(base, timeout_s: float) -> bool:
    """Wait until a report says both wheels stand still; False if none did within the time."""
    deadline = time.monotonic() + timeout_s
    while True:
        wheels = base.wheel_speeds()
        if wheels is not None and wheels.left_m_s == 0.0 and wheels.right_m_s == 0.0:
            return True
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        base.wait_for_report(min(0.2, left))


def _drive(args: argparse.Namespace) -> int:
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        raise UsageError(f"--for {args.seconds}: give a positive duration in seconds")
    from mbase_driver import MBase

    with MBase.open(config=_config(args), sim_config=args.config_data.sim_board) as base:
        start = base.odometry()
        end = time.monotonic() + args.seconds
        try:
            while time.monotonic() < end:
                commanded = base.set_velocity(args.speed, args.turn)
                time.sleep(0.05)
        finally:
            base.stop()
        wait_at_rest(base, _AT_REST_WAIT_S)
        state = _state(base)
        result = {
            "port": base.url,
            "commanded": {"speed_m_s": commanded[0], "turn_rad_s": commanded[1]},
            "seconds": args.seconds,
            "start": None
            if start is None
            else {"x_m": start.x_m, "y_m": start.y_m, "yaw_rad": start.yaw_rad},
            **state,
        }
    emit(
        result,
        json=args.json,
        line=f"drove {args.speed:g} m/s, {args.turn:g} rad/s for {args.seconds:g} s; stopped\n"
        + _line(state),
    )
    return 0


def _sim(args: argparse.Namespace) -> int:
    from mbase_driver import SimulatedBoard

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with SimulatedBoard(args.config_data.sim_board) as board:
        print(board.port, flush=True)
        print(f"simulated mBase board on {board.port}; Ctrl-C stops it", file=sys.stderr)
        end = math.inf if args.seconds is None else time.monotonic() + args.seconds
        while not stop.is_set() and time.monotonic() < end:
            stop.wait(0.2)
    return 0


def _replay(args: argparse.Namespace) -> int:
    from mbase_driver.capture import replay

    lines, stats = replay(args.file)
    emit(
        lambda: {
            "frames": [{"t_s": ln.stamp_s, "dir": ln.direction, "frame": ln.text} for ln in lines],
            "stats": {k: asdict(v) for k, v in stats.items()},
        },
        json=args.json,
        line=lambda: "\n".join(
            [f"{ln.stamp_s:10.6f} {ln.direction} {ln.text}" for ln in lines]
            + [
                f"# {name}: {s.frames} frames, {s.bad_checksum} bad checksums, "
                f"{s.bad_length} bad lengths, {s.skipped_bytes} bytes skipped"
                for name, s in stats.items()
            ]
        ),
    )
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    base = groups.add_parser(
        "base",
        help="the mBase-MR5 base: sim, status, drive, replay",
        description="The mBase-MR5 base over RS232 (or the simulated board).",
    )
    sub = base.add_subparsers(dest="command", metavar="COMMAND", required=True)
    port_help = "port URL: /dev/ttyUSB0, a pty path, socket://host:port, sim:// (default: config)"

    sim = sub.add_parser(
        "sim",
        help="serve a simulated board on a pseudo-terminal",
        description="Start a simulated mBase board; print the path of its pty (a stable "
        "symlink) on stdout and serve until Ctrl-C.",
    )
    sim.add_argument("--for", dest="seconds", type=float, help="stop after this many seconds")
    sim.set_defaults(handler=_sim)

    st = sub.add_parser(
        "status",
        help="live odometry, battery, IR and link statistics",
        description="Open the base and print odometry, battery, IR and link statistics.",
    )
    st.add_argument("--port", help=port_help)
    st.add_argument(
        "--for",
        dest="seconds",
        type=float,
        default=0.0,
        help="keep printing for this many seconds (default: once)",
    )
    st.add_argument("--interval", type=float, default=0.5, help="seconds between lines")
    st.add_argument("--capture", type=Path, help="record every byte each way to this file")
    st.add_argument("--json", action="store_true", help="print one JSON object at the end")
    st.set_defaults(handler=_status)

    dr = sub.add_parser(
        "drive",
        help="drive at a speed and turn rate for a time, then stop",
        description="Drive at --speed (m/s) and --turn (rad/s, counter-clockwise positive) "
        "for --for seconds, then stop and print the odometry. The base is stopped on any "
        "error or Ctrl-C.",
    )
    dr.add_argument("--port", help=port_help)
    dr.add_argument("--speed", type=float, default=0.0, help="forward speed, m/s")
    dr.add_argument("--turn", type=float, default=0.0, help="turn rate, rad/s")
    dr.add_argument("--for", dest="seconds", type=float, required=True, help="duration, s")
    dr.add_argument("--capture", type=Path, help="record every byte each way to this file")
    dr.add_argument("--json", action="store_true", help="print JSON on stdout")
    dr.set_defaults(handler=_drive)

    rp = sub.add_parser(
        "replay",
        help="decode a raw capture and print its frames",
        description="Decode a capture written with --capture (format in "
        "mbase_driver/capture.py): every frame each way with its time.",
    )
    rp.add_argument("file", type=Path, help="capture file")
    rp.add_argument("--json", action="store_true", help="print JSON on stdout")
    rp.set_defaults(handler=_replay)
