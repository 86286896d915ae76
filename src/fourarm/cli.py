"""The ``fourarm`` command line: argument parsing, progress and printing; no logic of its own."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from fourarm import __version__
from fourarm.errors import ConfigError, FourArmError
from fourarm.params import STRATEGIES, load_params, params_to_json, params_to_toml

EXIT_FAULTED = 3  # `run`: the trial ran, but the robots went to a safe stop
EXIT_DEVICES_LOST = 4  # `control`, `run --bridge`: the devices went silent; trial written


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"fourarm: error: {message}\n")


def _number(kind: type, what: str, low: float, high: float = float("inf"),
            low_inclusive: bool = True):
    """An argparse type: ``kind`` (int or float) within [low, high) (or (low, high))."""
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not ((v >= low if low_inclusive else v > low) and v < high):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v
    return parse


_positive_int = _number(int, "a whole number >= 0", 0)
_at_least_one = _number(int, "a whole number >= 1", 1)
_positive_float = _number(float, "a positive number of seconds (< 1e6)", 0.0, 1e6,
                          low_inclusive=False)


def cmd_params(args) -> int:
    p = load_params(args.config, args.strategy)
    if args.describe:
        from fourarm.params.io import describe

        for key, value, doc, src in describe(p):
            sys.stdout.write(f"{key} = {value!r}  # {doc}" + (f" [{src}]" if src else "") + "\n")
        return 0
    sys.stdout.write(params_to_json(p) + "\n" if args.json else params_to_toml(p))
    return 0


def cmd_run(args) -> int:
    from fourarm.strategies import registry
    from fourarm.trial.run import run_trial_to_dir

    strategy = registry.get(args.strategy)  # the paper's four or a registered variant
    p = load_params(args.config, strategy.base)
    out = Path(args.out or f"out/run_{strategy.name}_seed{args.seed}")
    if args.bridge:
        return _run_bridged(args, p, out)
    if args.rate_hz:
        raise ConfigError("--rate-hz is an option of the bridge: add --bridge, or set "
                          "[timing] control_dt_s in a --config file")
    result = run_trial_to_dir(
        p, out, seed=args.seed, participant=args.participant, max_time_s=args.max_time_s,
        video=args.video, progress=not args.quiet, rerun=args.rerun, variant=strategy.name,
        mcap=args.mcap)
    m = result.metrics
    print(f"{strategy.name}: {m['subtasks_completed']}/8 sub-tasks, falls {m['falls']}, "
          f"success {m['success']:.3f}, wrote {out}/")
    if m["faulted"]:
        print(f"fourarm: the robots went to a safe stop at t = {m['fault_t_s']:.2f} s: "
              f"{m['fault_reason']} (trial faulted)", file=sys.stderr)
        return EXIT_FAULTED
    return 0


def _bridge_outcome(name: str, m: dict, out: Path, rc: int, message: str) -> int:
    """One line for the trial, one for how the bridge ended; the exit status."""
    if not m:
        print(f"fourarm: error: {message}", file=sys.stderr)
        return rc or 1
    b = m.get("bridge", {})
    period = b.get("period") or {}
    print(f"{name}: {m['subtasks_completed']}/8 sub-tasks, falls {m['falls']}, success "
          f"{m['success']:.3f} over the bridge ({b.get('mode')}, tick period p50 "
          f"{period.get('period_p50_ms') or 0:.2f} ms, p99 {period.get('period_p99_ms') or 0:.2f}"
          f" ms), wrote {out}/")
    if rc == EXIT_DEVICES_LOST:
        print(f"fourarm: {message}", file=sys.stderr)
        return rc
    if message:
        print(f"fourarm: {message}", file=sys.stderr)
    if m.get("faulted"):
        print(f"fourarm: the robots went to a safe stop at t = {m['fault_t_s']:.2f} s: "
              f"{m['fault_reason']} (trial faulted)", file=sys.stderr)
        return EXIT_FAULTED
    return rc


def _run_bridged(args, p, out: Path) -> int:
    from fourarm.bridge.dds import check_interface
    from fourarm.bridge.launch import at_rate, run_bridged
    from fourarm.trial.folder import check_out_dir

    at_rate(p, args.rate_hz)  # a bad rate or interface fails here, before any process starts
    check_interface(args.interface)
    if args.participant not in ("default", "scripted"):
        from fourarm.operator.population import load_participant

        load_participant(args.participant)  # a bad file is one line here, not in a child
    check_out_dir(out).rmdir()  # the path is usable (the controller writes it)
    if args.video or args.rerun:
        raise ConfigError("--video and --rerun need the twin in this process: run without "
                          "--bridge, or replay the trial")
    if args.domain_id is None:
        args.domain_id = 100 + os.getpid() % 100  # a domain of its own per run
    rc, m, message = run_bridged(args, out)
    return _bridge_outcome(args.strategy, m, out, rc, message)


def cmd_control(args) -> int:
    from fourarm.bridge.launch import at_rate, control_to_dir
    from fourarm.strategies import registry

    strategy = registry.get(args.strategy)
    p = at_rate(load_params(args.config, strategy.base), args.rate_hz)
    out = Path(args.out or f"out/control_{strategy.name}_seed{args.seed}")
    rc, m, message = control_to_dir(
        p, out, variant=strategy.name, seed=args.seed, participant=args.participant_name,
        mcap=args.mcap, progress=not args.quiet, mode=args.bridge, max_time_s=args.max_time_s,
        domain_id=args.domain_id or 0, interface=args.interface,
        watchdog_periods=args.watchdog_periods, give_up_s=args.give_up_s, clock=args.clock)
    if args.quiet:  # run --bridge reports the trial; a lost link is said here too
        if message:
            print(f"fourarm control: {message}", file=sys.stderr)
        return rc if rc else (EXIT_FAULTED if m.get("faulted") else 0)
    return _bridge_outcome(strategy.name, m, out, rc, message)


def cmd_serve(args) -> int:
    from fourarm.bridge.launch import at_rate
    from fourarm.bridge.standin import serve
    from fourarm.operator.population import load_participant
    from fourarm.strategies import registry

    strategy = registry.get(args.strategy)
    p = at_rate(load_params(args.config, strategy.base), args.rate_hz)
    participant = args.participant
    if participant not in ("default", "scripted"):
        participant = load_participant(participant)  # a bad file fails here
    return serve(p, Path(args.report) if args.report else None,
                 Path(args.replay) if args.replay else None, participant=participant,
                 seed=args.seed, max_time_s=args.max_time_s, mode=args.bridge,
                 domain_id=args.domain_id or 0, interface=args.interface,
                 variant=strategy.name, watchdog_periods=args.watchdog_periods,
                 give_up_s=args.give_up_s)


def _bridge_options(sp, required: bool) -> None:
    """The options the bridge's three commands share."""
    from fourarm.bridge.watchdog import DEFAULT_GIVE_UP_S, DEFAULT_PERIODS

    if required:
        sp.add_argument("--bridge", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: the devices step when the commands arrive (bit for "
                             "bit the in-process trial); realtime: both at wall-clock pace")
    sp.add_argument("--domain-id", type=_number(int, "a DDS domain id 0-232", 0, 233),
                    default=None, help="DDS domain (default 0; run --bridge: one of its own)")
    sp.add_argument("--interface", default="lo", metavar="NAME",
                    help="network interface DDS may use (default lo: loopback only)")
    sp.add_argument("--rate-hz", type=int, choices=(200, 1000), default=None,
                    help="control rate (default 200 Hz, Appendix B; 1000: as KUKA FRI)")
    sp.add_argument("--watchdog-periods", type=_at_least_one, default=DEFAULT_PERIODS,
                    help="silent control periods before the arms hold and the platforms are "
                         f"freed (default {DEFAULT_PERIODS}: 50 ms at 200 Hz)")
    sp.add_argument("--give-up-s", type=_positive_float, default=DEFAULT_GIVE_UP_S,
                    help=f"silence that ends the run (default {DEFAULT_GIVE_UP_S:g} s)")


def cmd_demo(args) -> int:
    from fourarm.trial.run import run_demo

    run_demo(Path(args.out), seed=args.seed, max_time_s=args.max_time_s,
             progress=not args.quiet)
    return 0


def cmd_study(args) -> int:
    from fourarm.study.design import Conditions, parse_delays, parse_strategies, parse_tanks
    from fourarm.study.runner import run_study

    strategies = parse_strategies(args.strategies)
    s = run_study(Path(args.out), n_participants=args.participants, strategies=strategies,
                  seed=args.seed, workers=args.workers, ray_address=args.ray,
                  resume=args.resume, training=args.training, max_time_s=args.max_time_s,
                  progress=not args.quiet,
                  conditions=Conditions(parse_delays(args.delays), parse_tanks(args.tanks)))
    print(f"study: {s['rows']} scored trials ({s['failed']} failed) in {s['wall_s']:.0f} s; "
          f"wrote {args.out}/metrics.csv, stats.json, report.html")
    return 0 if s["failed"] == 0 else 1


def cmd_report(args) -> int:
    from fourarm.study.questionnaires import write_template
    from fourarm.study.report import build_report, load_study

    d = Path(args.dir)
    cfg, _ = load_study(d)  # one line and exit 2 when the folder is not a usable study
    if args.questionnaire_template:
        from fourarm.operator.population import participant_label

        parts = [participant_label(k) for k in range(cfg["participants"])]
        write_template(Path(args.questionnaire_template), parts, cfg["strategies"])
        print(f"wrote {args.questionnaire_template}")
        return 0
    q = Path(args.questionnaires) if args.questionnaires else None
    build_report(d, q)
    print(f"wrote {d}/stats.json and {d}/report.html")
    return 0


def cmd_play(args) -> int:
    from fourarm.play.session import play, timing_lines
    from fourarm.strategies import registry

    if (args.no_viewer or args.fast) and not args.keys:
        raise ConfigError("--no-viewer and --fast need --keys FILE (a live session needs the "
                          "view and the wall clock)")
    strategy = registry.get(args.strategy)
    p = load_params(args.config, strategy.base)
    out = Path(args.out or f"out/play_{strategy.name}_{args.device}")
    result, timing = play(p, out, args.device, args.max_time_s, keys=args.keys,
                          viewer=not args.no_viewer, other_foot=args.other_foot,
                          human_foot=args.foot, fast=args.fast, seed=args.seed,
                          variant=strategy.name)
    m = result.metrics
    print(f"{strategy.name} ({m['participant']}): {m['subtasks_completed']}/8 sub-tasks, falls "
          f"{m['falls']}, success {m['success']:.3f}, wrote {out}/")
    print(timing_lines(timing))
    return EXIT_FAULTED if m["faulted"] else 0


def cmd_replay(args) -> int:
    from fourarm.play import replay as rpl
    from fourarm.sim.replay import Replay

    d = Path(args.dir)
    if not (args.viewer or args.video or args.rerun):
        raise ConfigError("replay: choose at least one of --viewer, --video OUT.mp4, "
                          "--rerun OUT.rrd")
    rp = Replay(d)  # one line when the trial has no stored states
    if args.rerun:
        rpl.rerun_file(d, Path(args.rerun))
        print(f"wrote {args.rerun}")
    if args.video:
        n = rpl.video(rp, Path(args.video))
        print(f"wrote {args.video} ({n} frames)")
    if args.viewer:
        from fourarm.play.session import check_display

        check_display()
        rpl.viewer(rp)
    return 0


def cmd_bench(args) -> int:
    from fourarm.bench import main_bench

    return main_bench(args.json, args.quick, args.bridge)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="fourarm", description=(
        "Contact-initiated shared control of two supernumerary robot arms driven by the feet "
        "(strategies U, U+F, C, C+F), with a MuJoCo digital twin."))
    ap.add_argument("--version", action="version", version=f"fourarm {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sp = sub.add_parser("params", help="print every effective parameter (TOML or JSON)")
    sp.add_argument("--strategy", choices=STRATEGIES, help="strategy (default U+F)")
    sp.add_argument("--config", metavar="FILE", help="TOML file overriding any subset")
    sp.add_argument("--json", action="store_true", help="JSON instead of TOML")
    sp.add_argument("--describe", action="store_true",
                    help="one line per parameter: value, meaning and source")
    sp.set_defaults(func=cmd_params)

    sr = sub.add_parser("run", help="one 4A trial on the digital twin; writes the trial files")
    sr.add_argument("--strategy", required=True, metavar="S",
                    help=f"{', '.join(STRATEGIES)} or a registered variant "
                         "(fourarm/strategies/variants/)")
    sr.add_argument("--participant", default="default",
                    help="'default' (the typical virtual participant), 'scripted' (the "
                         "test driver) or a TOML file of participant parameters")
    sr.add_argument("--seed", type=_positive_int, default=0)
    sr.add_argument("--config", metavar="FILE")
    sr.add_argument("--max-time-s", type=_positive_float, default=300.0)
    sr.add_argument("--out", metavar="DIR")
    sr.add_argument("--video", action="store_true", help="also write trial.mp4")
    sr.add_argument("--rerun", action="store_true",
                    help="also write trial.rrd (Rerun: 3D scene and signals)")
    sr.add_argument("--mcap", action="store_true",
                    help="also write trial.mcap (ROS 2 schemas: Foxglove, ros2 bag)")
    sr.add_argument("--quiet", action="store_true", help="no progress bar")
    sr.add_argument("--bridge", choices=("lockstep", "realtime"), default=None,
                    help="run the stand-in (fourarm serve) and the controller (fourarm "
                         "control) as two processes over DDS on loopback")
    _bridge_options(sr, required=False)
    sr.set_defaults(func=cmd_run)

    sc = sub.add_parser("control", help="the strategy loop over DDS (ROS 2 topics): drives "
                        "the devices that publish the state; writes the trial files")
    sc.add_argument("--strategy", required=True, metavar="S")
    sc.add_argument("--config", metavar="FILE")
    sc.add_argument("--seed", type=_positive_int, default=0, help="recorded in the metrics")
    sc.add_argument("--max-time-s", type=_positive_float, default=300.0)
    sc.add_argument("--out", metavar="DIR")
    sc.add_argument("--mcap", action="store_true", help="also write trial.mcap")
    sc.add_argument("--participant-name", default="devices", help=argparse.SUPPRESS)
    sc.add_argument("--clock", choices=("devices", "stamps"), default="devices",
                    help="devices: the devices' step messages give each tick's time (the "
                         "stand-in); stamps: tick on the controller's own clock and take the "
                         "sample times from the header stamps (drivers that publish only the "
                         "standard messages; realtime)")
    sc.add_argument("--quiet", action="store_true")
    _bridge_options(sc, required=True)
    sc.set_defaults(func=cmd_control)

    sv = sub.add_parser("serve", help="a stand-in for the hardware: the twin and a virtual "
                        "participant behind the drivers' DDS topics")
    sv.add_argument("--strategy", required=True, metavar="S",
                    help="the strategy the participant is told it uses")
    sv.add_argument("--participant", default="default",
                    help="'default', 'scripted' or a TOML file of participant parameters")
    sv.add_argument("--config", metavar="FILE")
    sv.add_argument("--seed", type=_positive_int, default=0)
    sv.add_argument("--max-time-s", type=_positive_float, default=300.0)
    sv.add_argument("--report", metavar="FILE", help="write the devices' report (JSON)")
    sv.add_argument("--replay", metavar="FILE",
                    help="write the trial's exact replay (replay.npz: the devices' physics)")
    _bridge_options(sv, required=True)
    sv.set_defaults(func=cmd_serve)

    sd = sub.add_parser("demo", help="all four strategies, a comparison table, out/demo/")
    sd.add_argument("--out", default="out/demo", metavar="DIR")
    sd.add_argument("--seed", type=_positive_int, default=0)
    sd.add_argument("--max-time-s", type=_positive_float, default=300.0)
    sd.add_argument("--quiet", action="store_true")
    sd.set_defaults(func=cmd_demo)

    ss = sub.add_parser("study", help="N virtual participants x strategies, stats, report")
    ss.add_argument("--participants", type=_at_least_one, default=12)
    ss.add_argument("--strategies", default="U,U+F,C,C+F", help="comma list")
    ss.add_argument("--seed", type=_positive_int, default=0)
    grp = ss.add_mutually_exclusive_group()
    grp.add_argument("--workers", type=_at_least_one, default=None,
                     help="local processes (default: cores)")
    grp.add_argument("--ray", metavar="ADDRESS", default=None,
                     help="run on Ray: a cluster address, 'auto', or 'local'")
    ss.add_argument("--out", default="out/study", metavar="DIR")
    ss.add_argument("--resume", action="store_true", help="run only the missing trials")
    ss.add_argument("--training", action="store_true",
                    help="one unscored training trial per strategy first")
    ss.add_argument("--max-time-s", type=_positive_float, default=300.0)
    ss.add_argument("--delays", default="0", metavar="LIST",
                    help="network delays each way (s), crossed with --tanks, e.g. 0,0.05,0.1,0.2")
    ss.add_argument("--tanks", default="off", metavar="LIST",
                    help="the passivity layer: off, on or off,on")
    ss.add_argument("--quiet", action="store_true")
    ss.set_defaults(func=cmd_study)

    sp = sub.add_parser("report", help="rebuild statistics and report.html of a study folder")
    sp.add_argument("dir")
    sp.add_argument("--questionnaires", metavar="CSV",
                    help="answers of real participants (docs/questionnaires.md)")
    sp.add_argument("--questionnaire-template", metavar="CSV",
                    help="write an empty answer sheet for this study and exit")
    sp.set_defaults(func=cmd_report)

    sl = sub.add_parser("play", help="a person in the loop: drive the platforms with a "
                        "keyboard, gamepad or SpaceMouse, live 3D view; writes the trial files")
    sl.add_argument("--strategy", required=True, metavar="S",
                    help=f"{', '.join(STRATEGIES)} or a registered variant")
    sl.add_argument("--device", default="keyboard", choices=("keyboard", "gamepad",
                                                              "spacemouse"))
    sl.add_argument("--out", metavar="DIR")
    sl.add_argument("--max-time-s", type=_positive_float, default=300.0)
    sl.add_argument("--config", metavar="FILE")
    sl.add_argument("--seed", type=_positive_int, default=0)
    sl.add_argument("--other-foot", choices=("virtual",), default=None,
                    help="a virtual participant's leg drives the foot you do not")
    sl.add_argument("--foot", choices=("left", "right"), default="right",
                    help="the foot you drive with --other-foot virtual")
    sl.add_argument("--keys", metavar="FILE",
                    help="timed key presses ('<t_s> <key> down|up' per line) instead of a "
                         "live keyboard")
    sl.add_argument("--no-viewer", action="store_true", help="no 3D view (with --keys)")
    sl.add_argument("--fast", action="store_true",
                    help="virtual time: as fast as the machine runs (with --keys)")
    sl.set_defaults(func=cmd_play)

    sy = sub.add_parser("replay", help="a recorded trial again, exactly, from its stored states")
    sy.add_argument("dir")
    sy.add_argument("--viewer", action="store_true", help="MuJoCo's viewer at real time")
    sy.add_argument("--video", metavar="OUT.mp4", help="an MP4 (offscreen rendering)")
    sy.add_argument("--rerun", metavar="OUT.rrd", help="a Rerun recording")
    sy.set_defaults(func=cmd_replay)

    sb = sub.add_parser("bench", help="speed: strategy tick, participant, trial vs physics, study")
    sb.add_argument("--json", action="store_true")
    sb.add_argument("--quick", action="store_true", help="a reduced run in seconds")
    sb.add_argument("--bridge", action="store_true",
                    help="the DDS bridge instead: lockstep cost, realtime periods at 200 Hz "
                         "and 1 kHz, missed deadlines, loopback round trips")
    sb.set_defaults(func=cmd_bench)
    return ap


def _check_mujoco_gl() -> str | None:
    """MuJoCo initialises the OpenGL backend named by MUJOCO_GL at import time; a backend that
    is missing here makes every command fail. Say so in one line."""
    import os

    backend = os.environ.get("MUJOCO_GL")
    try:
        import mujoco  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - any failure of the GL backend
        if backend:
            return (f"MUJOCO_GL={backend}: MuJoCo cannot start this OpenGL backend "
                    f"({type(exc).__name__}); use MUJOCO_GL=egl, or unset it to run "
                    "without --video")
        return f"MuJoCo cannot be imported: {exc}"
    return None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("run", "demo", "study", "bench", "play", "replay", "serve"):
        problem = _check_mujoco_gl()
        if problem:
            print(f"fourarm: error: {problem}", file=sys.stderr)
            return 2
    from fourarm.study.runner import StudyInterrupted

    try:
        return args.func(args)
    except StudyInterrupted as exc:
        print(f"fourarm: {exc}", file=sys.stderr)
        return 130
    except FourArmError as exc:
        print(f"fourarm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fourarm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
