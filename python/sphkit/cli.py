"""The ``sphkit`` command line: ``sphkit paper`` reproduces the paper's table and figures,
``sphkit run`` solves a scene file, ``sphkit kernels`` plots the kernels and ``sphkit stability``
runs the stiff and extreme battery.

Its help is plain text: :func:`plain_text` turns this docstring's reStructuredText into it.
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from pathlib import Path

from .errors import SphkitWarning


def main(argv: list[str] | None = None) -> int:
    """The `sphkit` command: parse `argv` and run the subcommand; returns the exit status."""
    with warnings.catch_warnings():
        # the command prints a solve's warnings itself, in its report
        warnings.simplefilter("ignore", SphkitWarning)
        return _main(argv)


#: reStructuredText roles (``:func:`~a.b``` and the like) and literals, for :func:`plain_text`
_ROLE = re.compile(r":[a-z]+:`(~?)([^`<]*?)(?:\s*<[^>]*>)?`")
_LITERAL = re.compile(r"``(.+?)``|`([^`]+)`")


def plain_text(doc: str) -> str:
    """A docstring's reStructuredText as the plain text of a command's help: roles become their
    target (its last part after ``~``) or title, literals their text, and each paragraph one line."""
    text = _ROLE.sub(lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2), doc)
    text = _LITERAL.sub(lambda m: m.group(1) or m.group(2), text)
    paragraphs = [" ".join(line.strip() for line in block.splitlines()) for block in text.strip().split("\n\n")]
    return "\n\n".join(p for p in paragraphs if p)


#: each command's help line and, for its own help, a longer description (plain text)
_COMMANDS = {
    "kernels": (
        "plot every kernel and its derivatives; write the constants table",
        "Plot W and its first three derivatives for every kernel (one PNG each) and write their "
        "constants (normalisation, support, smoothness) as constants.csv and constants.md.",
    ),
    "paper": (
        "reproduce the paper's table and figures; error against run time",
        "Reproduce Chen & Yuan's Table 1 and Figures 1 to 4 under every reading of what the paper "
        "leaves unstated, sweep kernels, Laplacian forms and boundary treatments for error against "
        "run time, and write the CSV tables, the figures and report.md, which ties them together.",
    ),
    "run": (
        "solve one scene file (TOML) and report errors, times and what was built",
        "Solve the problem a scene file describes and print its errors, times, warnings and what "
        "was built. A bad scene or a failed solve exits with status 2, an interrupt (Ctrl-C) with 130; "
        'with --json the error is printed as {"error": {"type", "message", "key"}} on stdout as well. '
        "A mesh file the scene names must lie in the scene file's folder unless --allow-outside-paths.",
    ),
    "stability": (
        "run the stiff and extreme battery; write CSV, Markdown and plots",
        "Run the battery of stiff and extreme problems (stiff reactions, convection, resonance, "
        "millions of particles, irregular particles, extreme domain lengths, singular systems, and "
        "their time-dependent counterparts) and write stability.csv, stability.md and the stability maps.",
    ),
}


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(
        prog="sphkit",
        description=plain_text(__doc__.split("\n\n")[0]),
        epilog="'sphkit COMMAND --help' lists a command's options.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name: str) -> argparse.ArgumentParser:
        short, long = _COMMANDS[name]
        return sub.add_parser(name, help=short, description=long)

    kern = command("kernels")
    kern.add_argument("--out", default="sphkit-kernels", help="output folder (default: sphkit-kernels)")
    paper = command("paper")
    paper.add_argument("--out", default="sphkit-report", help="output folder (default: sphkit-report)")
    paper.add_argument("--quick", action="store_true", help="a reduced sweep (for tests), well under a minute")
    run = command("run")
    run.add_argument("scene", help="path to a scene .toml file")
    run.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    run.add_argument(
        "--allow-outside-paths",
        action="store_true",
        help="let the scene read a mesh file outside the scene file's folder (an absolute path elsewhere, or ..)",
    )
    run.add_argument("--plot", metavar="PNG", help="also draw the particles, normals, solution and error (2D/3D) here")
    run.add_argument(
        "--out",
        metavar="DIR",
        help="also write solution.csv (points, u, exact, error), report.json, solution.vtu for ParaView (a "
        "time-dependent scene: solution.pvd and one solution_<k>.vtu per output time; needs meshio) and, "
        "in 2D/3D, solution.png",
    )
    stab = command("stability")
    stab.add_argument("--out", default="sphkit-stability", help="output folder (default: sphkit-stability)")
    stab.add_argument("--quick", action="store_true", help="a small battery (well under a minute)")
    # --- end scenes and stability ---------------------------------------------------------
    args = parser.parse_args(argv)
    if args.command in ("paper", "kernels", "stability"):
        problem = _unusable_folder(args.out)
        if problem:
            print(f"sphkit {args.command}: --out {args.out!r}: {problem}", file=sys.stderr)
            return 2
        try:
            return _write(args)
        except OSError as exc:  # a full disk, a folder removed meanwhile
            print(f"sphkit {args.command}: writing to {args.out!r} failed: {exc.strerror or exc}", file=sys.stderr)
            return 2
    if args.out is not None:
        problem = _unusable_folder(args.out)
        if problem:
            print(f"sphkit run: --out {args.out!r}: {problem}", file=sys.stderr)
            return 2
    return _run(args)


def _unusable_folder(out: str) -> str:
    """Why `out` cannot take the output files (checked before any work), or "" when it can: it
    is created if missing, and a file is written and removed in it."""
    if not out.strip():
        return "give a folder name"
    path = Path(out)
    if path.exists() and not path.is_dir():
        return "exists and is not a folder"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".sphkit-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        return f"cannot write there ({exc.strerror or exc})"
    return ""


def _write(args) -> int:
    """The commands that write a report folder."""
    if args.command == "paper":
        from .studies.paper import run_paper

        paths = run_paper(args.out, quick=args.quick)
        print(f"wrote {len(paths)} files to {args.out}; start with {args.out}/report.md")
    elif args.command == "kernels":
        from .figures.kernels import write_kernel_report

        for path in write_kernel_report(args.out):
            print(path)
    elif args.command == "stability":
        from .studies.stability import write_stability_report

        def progress(row):
            print(
                f"{row['case']:4d} {row['family']:15s} {row['param']:18s} n={row['n']:<8d} h={row['h']:<5g} "
                f"{row['form']:10s} {row['status']:8s} {row['time']:.2f} s",
                file=sys.stderr,
                flush=True,
            )

        for path in write_stability_report(args.out, quick=args.quick, progress=None if args.quick else progress):
            print(path)
    # --- end scenes and stability ---------------------------------------------------------
    return 0


# --- scenes and stability ----------------------------------------------------------------
def _run(args) -> int:
    """`sphkit run`: errors in the scene or the solve go to stderr with exit status 2 (and, with
    --json, to stdout as ``{"error": {"type", "message", "key"}}``)."""
    import json

    from . import SphkitError
    from .scene import load_scene, scene_report, solve_scene

    try:
        scene = load_scene(args.scene, allow_outside_paths=args.allow_outside_paths)
        # a time-dependent run shows its progress where someone watches the terminal
        result = solve_scene(scene, progress=sys.stderr.isatty())
        if result is None:  # a rank other than 0 of a distributed run: rank 0 reports
            return 0
        report = scene_report(scene, result)
        if args.plot:
            from .figures.solution import plot_solution

            plot_solution(result, scene.problem.parts, args.plot, scene.title)
        if args.out is not None:
            _write_solution(Path(args.out), scene, result, report)
    except KeyboardInterrupt:
        _say(f"sphkit run: {args.scene}: interrupted", file=sys.stderr)
        if args.json:
            print(json.dumps({"error": {"type": "KeyboardInterrupt", "message": "interrupted", "key": None}}))
        return INTERRUPTED
    except (ValueError, TypeError, SphkitError, MemoryError, OSError) as exc:
        _say(f"sphkit run: {args.scene}: {exc}", file=sys.stderr)
        if args.json:  # a driver script gets something to parse
            print(json.dumps({"error": _error_json(exc)}))
        return 2
    except Exception as exc:  # a failure no check foresaw: still one line, not a traceback
        _say(f"sphkit run: {args.scene}: {type(exc).__name__}: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"error": _error_json(exc)}))
        return 2
    if args.json:
        print(json.dumps(report, allow_nan=False))
        return 0
    _say(
        f"{report['title']}: {report['particles']}, {report['dim']}D, {report['kernel']}, {report['laplacian']}, "
        f"{report['boundary']}"
    )
    for k, v in report.get("errors", {}).items():
        _say(f"  error {k}: {v:.3e}" if v is not None else f"  error {k}: n/a")
    if "integrator" in report:
        _say(f"  {report['integrator']}: {report['steps']} steps of {report['dt']:.4g} to t = {report['t_end']:g}")
    else:
        cond = report["condition"]
        solved = f"  {report['solver']}" + (f", {report['iterations']} iterations" if report["iterations"] else "")
        _say(
            f"{solved}, backward error {report['backward_error']:.2e}, condition {cond:.2e}"
            if cond is not None
            else f"{solved}, backward error {report['backward_error']:.2e}"
        )
    _say(f"  time {report['times']['total']:.3f} s")
    for w in report["warnings"]:
        _say(f"  warning: {w}")
    for b in report["built"]:
        _say(f"  built: {b['text']}")
    return 0


# --- end scenes and stability ------------------------------------------------------------

#: the exit status after an interrupt (Ctrl-C): 128 + SIGINT, as shells report it
INTERRUPTED = 130

#: a scene error's message starts with the dotted key it is about
_KEY = re.compile(r"^([A-Za-z_][\w\[\]]*(?:\.[\w\[\]]+)*): ")


def _error_json(exc: BaseException) -> dict:
    """The error as `sphkit run --json` prints it: its type, message and the scene key named
    (an unknown key's own name; None when the message names none)."""
    from .scene import UnknownKeyError

    message = str(exc)
    if isinstance(exc, UnknownKeyError):
        return {"type": type(exc).__name__, "message": message, "key": exc.key}
    match = _KEY.match(message)
    named = match.group(1) if match else ""
    key = named if named.split(".")[0].split("[")[0] in _TOP_KEYS else None
    return {"type": type(exc).__name__, "message": message, "key": key}


#: the top-level keys of a scene: a message starting with one of them names a key
_TOP_KEYS = ("title", "description", "problem", "particles", "kernel", "operator", "solver", "time")


def _write_solution(out: Path, scene, result, report: dict) -> None:
    """solution.csv, report.json, solution.vtu (a time-dependent scene: solution.pvd and its
    steps) and (2D/3D) solution.png in `out`; without meshio the ParaView files are left out,
    with a note on stderr."""
    import json

    import numpy as np

    from .evolution import EvolveResult

    dim = result.points.shape[1]
    columns = [result.points, result.u[:, None]]
    names = [*("x", "y", "z")[:dim], "u"]
    if result.exact is not None:
        columns += [result.exact[:, None], (result.u - result.exact)[:, None]]
        names += ["exact", "error"]
    np.savetxt(
        out / "solution.csv", np.hstack(columns), delimiter=",", header=",".join(names), comments="", fmt="%.17g"
    )
    (out / "report.json").write_text(json.dumps(report, allow_nan=False, indent=1) + "\n")
    try:
        result.save(out / ("solution.pvd" if isinstance(result, EvolveResult) else "solution.vtu"))
    except ImportError as exc:
        _say(f"sphkit run: no ParaView files in {out}: {exc}", file=sys.stderr)
    if dim > 1:
        from .figures.solution import plot_solution

        plot_solution(result, scene.problem.parts, out / "solution.png", scene.title)


#: control characters (C0 but tab and newline, DEL, C1): a scene's text must not reach the
#: terminal as escape sequences
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def _say(text: str, file=None) -> None:
    """Print `text` with control characters shown as escapes (\\x1b), not sent to the terminal."""
    print(_CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text), file=file)


def console() -> int:
    """The `sphkit` console script: `main`, quiet when its reader (`head`, a pager) hangs up,
    one line and status 2 when its output cannot be written (a full disk), and status 130 on an
    interrupt outside a command's own handling."""
    import os

    try:
        status = main()
        sys.stdout.flush()  # a full disk shows here, while it can still be reported
        return status
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    except OSError as exc:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        print(f"sphkit: writing the output failed: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sphkit: interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(console())
