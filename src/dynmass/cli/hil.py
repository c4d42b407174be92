"""``dynmass hil serve`` / ``dynmass hil control``: real-time hardware in the loop over UDP.

``serve`` paces the example shaker + spacecraft to the wall clock and waits for a
controller; ``control`` runs the built-in sine controller against it as a separate
process.  The protocol is documented in ``docs/realtime.md`` and
:mod:`dynmass.timedomain.protocol`.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import typer

from ._common import guarded

hil_app = typer.Typer(
    name="hil",
    help="Real-time hardware in the loop: the simulated shaker + spacecraft paced to the wall clock "
    "(serve) and the built-in sine controller as an external process (control), over UDP.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

_DEFAULT_CHANNELS = "C1,C2,C3,C4,My,201-Tz,Fz,202-Tz"
# Defaults of these options are defined once, in dynmass.timedomain.realtime (DEFAULT_*); the options take
# None and resolve it there, so that `--help` does not import the numerical stack.
_D = "(default: realtime.{} = {} -- see docs/realtime.md)"


def _sigterm_as_interrupt() -> None:
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _write_port_file(path: Path, port: int) -> None:
    from dynmass.report import atomic_write_bytes

    atomic_write_bytes(path, f"{port}\n".encode())


def _read_port_file(path: Path, timeout: float) -> int:
    t_end = time.monotonic() + timeout
    while True:  # bounded by the timeout
        try:
            txt = path.read_text().strip()
            if txt:
                return int(txt)
        except (OSError, ValueError):
            pass
        if time.monotonic() >= t_end:
            raise typer.BadParameter(f"no port in {path} after {timeout:g} s", param_hint="--port-file")
        time.sleep(0.05)


@hil_app.command("serve")
@guarded
def serve(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (loopback by default)."),
    port: int = typer.Option(0, "--port", help="UDP port (0: an ephemeral port, printed and written to --port-file)."),
    port_file: Path | None = typer.Option(None, "--port-file", help="Write the port number to this file (atomically)."),
    fs: float = typer.Option(10000.0, "--fs", help="Sample rate (Hz)."),
    block: int = typer.Option(10, "--block", help="Samples per block (period = block / fs)."),
    modes: int = typer.Option(30, "--modes", help="System modes kept in the plant."),
    amplifier: str = typer.Option("voltage", "--amplifier", help="Amplifier mode: voltage or current."),
    channels: str = typer.Option(_DEFAULT_CHANNELS, "--channels", help="Comma-separated outputs sent in every RESPONSE."),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="Injected delay of every RESPONSE (ms)."),
    on_miss: str = typer.Option("zero", "--on-miss", help="Missing drive block: zero (ramp to zero) or hold."),
    timeout: float | None = typer.Option(None, "--timeout", help="No drive for this long (s) -> controller lost, stop "
                                         + _D.format("DEFAULT_TIMEOUT", "2 s")),
    wait: float = typer.Option(60.0, "--wait", help="Time allowed for a controller to connect (s)."),
    max_duration: float = typer.Option(600.0, "--max-duration", help="Cap on the run (s)."),
    spin_us: float = typer.Option(200.0, "--spin-us", help="Busy-wait before each deadline (us)."),
    float64: bool = typer.Option(False, "--float64/--float32", help="Payload precision of the responses."),
    log: str = typer.Option("dynmass-hil.nc", "--log", help="Run log (netCDF); '' for none."),
    window: int = typer.Option(256, "--window", min=1, help="DRIVE blocks accepted ahead of the next tick."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as one JSON line too."),
    rt_priority: int = typer.Option(0, "--rt-priority", help="Run under SCHED_FIFO at this priority (0: off)."),
    accept: list[str] = typer.Option([], "--accept", help="Accept a session only from HOST:PORT (or HOST: any "
                                     "port); repeatable. Other senders are 'foreign', never parsed."),
    token: str = typer.Option("", "--token", help="Session token the HELLO must carry ('auto': a random one, printed; "
                              "'': none). Give it to `control --token`."),
    resync_ms: float | None = typer.Option(None, "--resync-ms", help="A tick later than this (ms) re-anchors the "
                                           "clock (a counted stall) instead of catching up back to back "
                                           + _D.format("DEFAULT_RESYNC", "0.1 s")),
    miss_budget: float | None = typer.Option(None, "--miss-budget", help="Real-time verdict: met when at most this % "
                                             "of the blocks missed their deadline (stalls included) "
                                             + _D.format("DEFAULT_MISS_BUDGET", "1 %")),
    strict: bool = typer.Option(False, "--strict", help="Exit 8 when a completed run did not meet real time."),
) -> None:
    """Serve the example shaker + spacecraft in real time; print the real-time report at the end."""
    from dynmass.examples.setups import example_plant, example_shaker
    from dynmass.timedomain import realtime as rt
    from dynmass.timedomain.realtime import HilServer, new_token, set_realtime_priority

    session_token = new_token() if token == "auto" else (token or None)
    _sigterm_as_interrupt()
    if rt_priority > 0:
        print(set_realtime_priority(rt_priority), flush=True)
    plant = example_plant(n_modes=modes)
    shaker = example_shaker(amplifier)
    chans = [c.strip() for c in channels.split(",") if c.strip()]
    link = link_options(latency_ms=latency_ms, timeout=timeout, spin_us=spin_us, float64=float64, window=window)
    server = HilServer(plant, shaker, fs, block, chans, link=link, host=host, port=port, on_miss=on_miss, wait=wait,
                       max_duration=max_duration, accept=accept or None, token=session_token,
                       resync=rt.DEFAULT_RESYNC if resync_ms is None else resync_ms * 1e-3,
                       miss_budget=rt.DEFAULT_MISS_BUDGET if miss_budget is None else miss_budget, strict=strict)
    with server:
        print(f"dynmass hil: listening on {server.address[0]}:{server.address[1]} ({server!r})", flush=True)
        if session_token is not None:
            print(f"dynmass hil: session token {session_token} (give it to `dynmass hil control --token`)", flush=True)
        if port_file is not None:
            _write_port_file(port_file, server.address[1])
        try:
            res = server.run()
        except KeyboardInterrupt:  # pragma: no cover - run() handles it; a second ^C lands here
            raise typer.Exit(EXIT_INTERRUPTED) from None
    print(res.report(), flush=True)
    if log:
        path = res.to_netcdf(Path(log))
        print(f"  log: {path}", flush=True)
    if as_json:
        s = res.stats()
        print(json.dumps({"status": res.status, "reason": res.reason, "exit_code": res.exit_code, "counts": res.counts,
                          **{k: v for k, v in s.items() if not isinstance(v, dict)},
                          **{f"{k}_{q}": v for k, d in s.items() if isinstance(d, dict) for q, v in d.items()}},
                         default=float, allow_nan=True), flush=True)
    raise typer.Exit(res.exit_code)


EXIT_INTERRUPTED = 5


def link_options(*, latency_ms: float = 0.0, timeout: float | None = None, spin_us: float | None = None,
                 float64: bool = False, window: int | None = None, lead: int = 1, spare: int = -1) -> Any:
    """The command-line options of the link as a ``LinkOptions`` (the one place they are mapped):
    milliseconds and microseconds to seconds, ``None`` to the defaults, ``spare < 0`` to automatic."""
    from dynmass.timedomain.realtime import LinkOptions

    default = LinkOptions()
    return LinkOptions(latency=latency_ms * 1e-3, timeout=default.timeout if timeout is None else timeout,
                       window=default.window if window is None else window,
                       spin=default.spin if spin_us is None else spin_us * 1e-6, float64=float64, lead=lead,
                       spare=None if spare < 0 else spare)


@hil_app.command("control")
@guarded
def control(
    host: str = typer.Option("127.0.0.1", "--host", help="Server address."),
    port: int = typer.Option(0, "--port", help="Server UDP port (or --port-file)."),
    port_file: Path | None = typer.Option(None, "--port-file", help="Read the server port from this file (waits for it)."),
    fmin: float = typer.Option(20.0, "--fmin", help="Sweep start frequency (Hz)."),
    fmax: float = typer.Option(80.0, "--fmax", help="Sweep end frequency (Hz)."),
    rate: float = typer.Option(2.0, "--rate", help="Sweep rate (oct/min)."),
    level: float = typer.Option(1.0, "--level-g", help="Control level (g)."),
    modes: int = typer.Option(30, "--modes", help="System modes of the local model used for the pre-test."),
    amplifier: str = typer.Option("voltage", "--amplifier", help="Amplifier mode of the local pre-test model."),
    compression: float | None = typer.Option(None, "--compression", help="Fraction of the dB error corrected per "
                                             "block; for the default 1 ms block, keep compression / block period for "
                                             "others " + _D.format("DEFAULT_COMPRESSION", "0.003")),
    delay: int = typer.Option(1, "--delay", help="Total measurement-to-drive delay (blocks) (>= --lead to match offline)."),
    lead: int = typer.Option(1, "--lead", help="Send the drive this many blocks ahead (round-trip budget)."),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="Injected delay of every DRIVE (ms)."),
    limits: bool = typer.Option(True, "--limits/--no-limits", help="Notching limits My 8 kN m, oxidiser tank 3 g."),
    drive0: float | None = typer.Option(None, "--drive0", help="Initial drive amplitude (V) (default: pre-test)."),
    timeout: float | None = typer.Option(None, "--timeout", help="No response for this long (s) -> server lost "
                                         + _D.format("DEFAULT_TIMEOUT", "2 s")),
    connect_timeout: float = typer.Option(30.0, "--connect-timeout", help="Time allowed for the handshake (s)."),
    float64: bool = typer.Option(False, "--float64/--float32", help="Payload precision of the drives."),
    spare: int = typer.Option(-1, "--spare", help="Continuation blocks sent with each drive (-1: 200 ms worth)."),
    log: str = typer.Option("", "--log", help="Controller log (netCDF); '' (default) for none."),
    rt_priority: int = typer.Option(0, "--rt-priority", help="Run under SCHED_FIFO at this priority (0: off)."),
    token: str = typer.Option("", "--token", help="The session token printed by `serve --token`."),
    local_port: int = typer.Option(0, "--local-port", help="Send from this UDP port (for `serve --accept HOST:PORT`; "
                                   "0: an ephemeral one)."),
) -> None:
    """Run the built-in sine controller against `dynmass hil serve` as an external process."""
    from dynmass import timedomain as td
    from dynmass.examples.setups import example_setup
    from dynmass.timedomain import realtime as rt
    from dynmass.timedomain.realtime import HilController, clean_text, pretest_gain, set_realtime_priority

    _sigterm_as_interrupt()
    if rt_priority > 0:
        print(set_realtime_priority(rt_priority), flush=True)
    if port_file is not None:
        port = _read_port_file(port_file, connect_timeout)
    if not 0 < port < 65536:
        raise typer.BadParameter("give the server port (--port or --port-file)", param_hint="--port")
    plant, shaker, ctrl = example_setup(fmin, fmax, rate, level, n_modes=modes, mode=amplifier, limits=limits)
    ctrl = ctrl.replace(compression=rt.DEFAULT_COMPRESSION if compression is None else compression, delay=delay,
                        drive0=drive0)
    gain = None if drive0 is not None else pretest_gain(plant, shaker, ctrl)
    link = link_options(latency_ms=latency_ms, timeout=timeout, float64=float64, lead=lead, spare=spare)
    client = HilController(ctrl, (host, port), gain=gain, link=link, connect_timeout=connect_timeout,
                           token=token or None, local_port=local_port)
    eff = max(delay, lead)
    print(f"dynmass hil control: {ctrl!r} (the update becomes the server's block period); lead {lead}, effective "
          f"delay {eff} blocks (an integral loop is stable for compression < {td.stability_limit(eff):.3g})", flush=True)
    res = client.run()
    e = res.control_error_db()
    err = f"{float(abs(e).max()):.3f} dB" if e.size else "-"
    print(f"{res!r}\n  status {res.status}{' -- ' + clean_text(res.reason) if res.reason else ''}; max |control - reference| "
          f"{err}; counts {res.counts}", flush=True)
    if log:
        print(f"  log: {res.to_netcdf(Path(log))}", flush=True)
    raise typer.Exit(res.exit_code)


def register(app: typer.Typer) -> None:
    app.add_typer(hil_app, name="hil")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(hil_app())
