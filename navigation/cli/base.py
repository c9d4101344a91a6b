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

from navigation.cli._common import emit, print_json, up_to, within

if TYPE_CHECKING:
    from mbase_driver import MBase

__all__ = ["add_parsers"]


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
        end = time.monotonic() + (args.seconds or 0.0)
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


def _clamped(args: argparse.Namespace, cfg) -> list[str]:
    """What the driver clamps of --speed and --turn to the base's limits, in words."""
    notes = []
    for flag, asked, key, limit, unit in (
        ("--speed", args.speed, "max_speed_m_s", cfg.max_speed_m_s, "m/s"),
        ("--turn", args.turn, "max_turn_rad_s", cfg.max_turn_rad_s, "rad/s"),
    ):
        if abs(asked) > limit:
            notes.append(f"{flag} {asked:g} clamped to the limit {limit:g} {unit} ([base] {key})")
    return notes


def _drive(args: argparse.Namespace) -> int:
    from mbase_driver import MBase

    cfg = _config(args)
    with MBase.open(config=cfg, sim_config=args.config_data.sim_board) as base:
        start = base.odometry()
        end = time.monotonic() + args.seconds
        try:
            while True:
                commanded = base.set_velocity(args.speed, args.turn)
                if time.monotonic() >= end:
                    break
                time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        finally:
            base.stop()
        # the STOP is repeated until the board's reports show both wheels at rest; a link that
        # is lost and not back in time raises LinkLostError: the base may still be moving
        base.ensure_stopped(cfg.stop_confirm_s)
        state = _state(base)
        result = {
            "port": base.url,
            "asked": {"speed_m_s": args.speed, "turn_rad_s": args.turn},
            "commanded": {"speed_m_s": commanded[0], "turn_rad_s": commanded[1]},
            "seconds": args.seconds,
            "start": None
            if start is None
            else {"x_m": start.x_m, "y_m": start.y_m, "yaw_rad": start.yaw_rad},
            **state,
        }
    notes = _clamped(args, cfg)
    lost = state["link"]["reconnects"]
    if lost:
        notes.append(
            f"the link was lost and came back {lost} time(s); while it was down the base "
            "kept its last velocity"
        )
    emit(
        result,
        json=args.json,
        line=f"drove {commanded[0]:g} m/s, {commanded[1]:g} rad/s for {args.seconds:g} s"
        + "".join(f"; {n}" for n in notes)
        + "; stopped: the board reports both wheels at rest\n"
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


_DAY_S = 86400.0
# the flags' physical ranges: the MR5's top speed (PROTOCOL.md), the largest turn-rate limit
# [base] accepts; within them the driver clamps to the configured limits and the output says so
_TOP_SPEED_M_S = 1.5
_TOP_TURN_RAD_S = math.pi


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
    sim.add_argument(
        "--for",
        dest="seconds",
        type=up_to(_DAY_S, "s"),
        help="stop after this many seconds, at most a day (default: serve until Ctrl-C)",
    )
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
        type=up_to(_DAY_S, "s"),
        help="keep printing for this many seconds, at most a day (default: once)",
    )
    st.add_argument(
        "--interval",
        type=up_to(3600.0, "s"),
        default=0.5,
        help="seconds between lines, at most an hour (default 0.5)",
    )
    st.add_argument("--capture", type=Path, help="record every byte each way to this file")
    st.add_argument("--json", action="store_true", help="print one JSON object at the end")
    st.set_defaults(handler=_status)

    dr = sub.add_parser(
        "drive",
        help="drive at a speed and turn rate for a time, then stop",
        description="Drive at --speed (m/s) and --turn (rad/s, counter-clockwise positive) "
        "for --for seconds, then stop and print the odometry. Speeds beyond the base's "
        "limits ([base] max_speed_m_s, max_turn_rad_s) are clamped, and the output says so. "
        "The base is stopped on any error or Ctrl-C; the command succeeds only once the "
        "board's reports show both wheels at rest (waiting [base] stop_confirm_s, a "
        "reconnect included). If the link is lost and not back, it fails: the base may "
        "still be moving at its last velocity. Negative values: --speed=-0.2, --turn=-0.5.",
    )
    dr.add_argument("--port", help=port_help)
    dr.add_argument(
        "--speed",
        type=within(_TOP_SPEED_M_S, "m/s"),
        default=0.0,
        help=f"forward speed, m/s, -{_TOP_SPEED_M_S:g} to {_TOP_SPEED_M_S:g} (backwards: "
        "--speed=-0.2); clamped to [base] max_speed_m_s",
    )
    dr.add_argument(
        "--turn",
        type=within(_TOP_TURN_RAD_S, "rad/s"),
        default=0.0,
        help=f"turn rate, rad/s, counter-clockwise positive, -{_TOP_TURN_RAD_S:.4g} to "
        f"{_TOP_TURN_RAD_S:.4g} (clockwise: --turn=-0.5); clamped to [base] max_turn_rad_s",
    )
    dr.add_argument(
        "--for",
        dest="seconds",
        type=up_to(3600.0, "s"),
        required=True,
        help="duration, s, at most an hour",
    )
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
