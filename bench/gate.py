"""The benchmark gate: is the working tree slower than a given commit on the headline cases?

    python3 bench/gate.py --ref <commit> [--rounds 5] [--tiny] [--cases a,b,c] [--threshold 0.10] [--out FILE]
    python3 bench/gate.py --ref-path DIR ...   (an already built tree, or its python/ folder, as the reference)

Builds, unless ``--no-build``:

- the reference commit in a detached git worktree beside the repository, under the cache
  (``--cache``, default /tmp/sphkit-gate/<full sha>), reused while it holds an extension built
  for that sha. Cargo builds it with the working tree's own target directory (from ``cargo
  metadata``), so the dependencies are already compiled and only the sphkit crate recompiles;
  the extension is copied into the worktree's python/sphkit at once, since the next build in
  the shared target directory replaces it;
- then the working tree, as ``make dev`` does, so that the shared target directory and
  python/sphkit/_native.abi3.so end as the working tree's build.

Cargo fingerprints the sphkit crate by paths relative to the package, so after a build of one
tree it takes the other tree's older sources for fresh. The gate records in the target
directory which tree it built last and cleans the sphkit crate (``cargo clean -p sphkit``, the
dependencies stay) before building another; and it refuses to compare two identical extensions
built from different Rust sources.

Then it measures, alternated in one run: in every round, every case runs in a fresh process
against each tree (bench/headline.py from this working tree, with PYTHONPATH set to the
tree's python folder, RAYON_NUM_THREADS unset), the tree going first alternating from round to
round. A tree's time for a case is the median over the rounds of each process's median. A case
whose ratio (working tree / reference) exceeds 1 + threshold gets ``--extra-rounds`` more rounds
before it is called slower.

Prints a Markdown table (and writes it to ``--out``). Exit status: 0 when no case is slower,
1 when one is, 2 when something could not be built or measured.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from headline import CASES
from machine import cpu_model, report

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
HEADLINE = BENCH / "headline.py"
EXTENSION = Path("sphkit") / "_native.abi3.so"
#: written into a reference worktree once its extension is in place: the sha it was built from
MARKER = ".sphkit-gate-built"
#: written into the target directory after each of the gate's builds: the tree it built
STAMP = ".sphkit-gate-tree"
SIDES = ("ref", "new")


class GateError(Exception):
    """A step the gate cannot complete (a build, a worktree, a missing extension)."""


# --- the verdict -------------------------------------------------------------------------


@dataclass
class Samples:
    """The per-process medians of one case, per side, and the first error met."""

    ref: list[float] = field(default_factory=list)
    new: list[float] = field(default_factory=list)
    error: str | None = None


def ratio(s: Samples) -> float:
    """Working tree over reference, each the median of its per-process medians."""
    return statistics.median(s.new) / statistics.median(s.ref)


def verdict(s: Samples, threshold: float) -> str:
    """``slower`` above 1 + threshold, ``faster`` below 1 / (1 + threshold), else ``same``;
    ``failed`` when a run failed or a side has no time."""
    if s.error or not s.ref or not s.new:
        return "failed"
    r = ratio(s)
    if r > 1 + threshold:
        return "slower"
    if r < 1 / (1 + threshold):
        return "faster"
    return "same"


def compare(
    cases: list[str],
    run: Callable[[str, str], float],
    rounds: int,
    threshold: float,
    extra_rounds: int = 2,
    log: Callable[[str], None] = lambda _: None,
) -> dict[str, Samples]:
    """Measure every case ``rounds`` times per side with ``run(side, case)`` (seconds; raises
    GateError on failure), the first side alternating by round, then give each case found
    slower ``extra_rounds`` more rounds. Returns the samples per case."""
    samples = {c: Samples() for c in cases}

    def one_round(k: int, names: list[str]) -> None:
        order = SIDES if k % 2 == 0 else SIDES[::-1]
        for c in names:
            s = samples[c]
            if s.error:
                continue
            for side in order:
                try:
                    getattr(s, side).append(run(side, c))
                except GateError as exc:
                    s.error = f"{side}: {exc}"
                    break
            if not s.error:
                log(f"round {k + 1}: {c}: ref {s.ref[-1]:.4g} s, new {s.new[-1]:.4g} s")

    for k in range(rounds):
        one_round(k, cases)
    slower = [c for c in cases if verdict(samples[c], threshold) == "slower"]
    if slower and extra_rounds > 0:
        log(f"over the threshold: {', '.join(slower)}: {extra_rounds} more rounds")
        for k in range(rounds, rounds + extra_rounds):
            one_round(k, slower)
    return samples


def exit_status(samples: dict[str, Samples], threshold: float) -> int:
    """1 if a case is slower, else 2 if one failed, else 0."""
    verdicts = {verdict(s, threshold) for s in samples.values()}
    return 1 if "slower" in verdicts else 2 if "failed" in verdicts else 0


def table(samples: dict[str, Samples], threshold: float, header: list[str]) -> list[str]:
    """The Markdown lines: the header, then one row per case."""
    lines = [
        *header,
        "",
        "| case | reference median (s) | working tree median (s) | new / ref | verdict |",
        "|---|---:|---:|---:|---|",
    ]
    for c, s in samples.items():
        med = lambda xs: f"{statistics.median(xs):.4g}" if xs else "-"  # noqa: E731
        v = verdict(s, threshold)
        r = f"{ratio(s):.3f}" if v != "failed" else "-"
        rounds = min(len(s.ref), len(s.new))
        note = f" ({s.error})" if s.error else f" ({rounds} round{'s' * (rounds != 1)})" if v == "slower" else ""
        lines.append(f"| {c} | {med(s.ref)} | {med(s.new)} | {r} | {v}{note} |")
    return lines


# --- the trees -----------------------------------------------------------------------------


def say(text: str) -> None:
    """Progress, on stderr (the table goes to stdout)."""
    print(f"gate: {text}", file=sys.stderr, flush=True)


def git(*args: str, cwd: Path = ROOT, check: bool = True) -> str:
    """A git command's stripped stdout."""
    proc = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise GateError(f"git {' '.join(args)}: {proc.stderr.strip()}")
    return proc.stdout.strip() if proc.returncode == 0 else ""


def resolve(ref: str) -> str:
    """The full sha of the commit ``ref`` names."""
    return git("rev-parse", "--verify", f"{ref}^{{commit}}")


def tree_label(path: Path) -> str:
    """A tree's short sha, marked when it has uncommitted changes to tracked files."""
    sha = git("rev-parse", "--short", "HEAD", cwd=path, check=False)
    if not sha:
        return str(path)
    dirty = git("status", "--porcelain", "--untracked-files=no", cwd=path, check=False)
    return f"{sha} + uncommitted changes" if dirty else sha


def target_directory() -> Path:
    """The working tree's cargo target directory."""
    proc = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"], cwd=ROOT, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise GateError(f"cargo metadata: {proc.stderr.strip()}")
    return Path(json.loads(proc.stdout)["target_directory"])


def worktree(sha: str, cache: Path) -> Path:
    """The detached worktree of ``sha`` under ``cache``, added (or re-added when stale)."""
    path = cache / sha
    git("worktree", "prune")  # entries whose folder was deleted (a cleared /tmp)
    registered = {
        Path(line.split(" ", 1)[1]).resolve()
        for line in git("worktree", "list", "--porcelain").splitlines()
        if line.startswith("worktree ")
    }
    if path.exists():
        head = git("rev-parse", "HEAD", cwd=path, check=False)
        if path.resolve() in registered and head == sha:
            return path
        say(f"{path} is not a worktree of {sha[:10]}: removing it")
        if path.resolve() in registered:
            git("worktree", "remove", "--force", str(path))
        else:
            shutil.rmtree(path)
        git("worktree", "prune")
    cache.mkdir(parents=True, exist_ok=True)
    say(f"adding a worktree of {sha[:10]} at {path}")
    git("worktree", "add", "--detach", str(path), sha)
    return path


def cargo_build(src: Path, target: Path, label: str) -> tuple[Path, os.stat_result]:
    """``cargo build --release --features python`` of the tree at ``src`` into ``target``;
    returns the extension library it produced and its status when cargo finished."""
    env = {**os.environ, "CARGO_TARGET_DIR": str(target), "PYO3_BUILD_EXTENSION_MODULE": "1"}
    stamp = target / "release" / STAMP
    last = stamp.read_text().strip() if stamp.is_file() else ""
    if last != str(src.resolve()):
        # cargo fingerprints the sphkit crate by paths relative to the package: after a build of
        # another tree it compares only mtimes, and sources older than that build look fresh.
        # Cleaning the crate alone rebuilds it and keeps its dependencies.
        say(f"cleaning the sphkit crate in {target}: its last build was of {last or 'an unrecorded tree'}")
        clean = subprocess.run(["cargo", "clean", "--release", "-p", "sphkit"], cwd=src, env=env)
        if clean.returncode != 0:
            raise GateError(f"cargo clean -p sphkit failed (exit {clean.returncode})")
    stamp.unlink(missing_ok=True)
    cmd = ["cargo", "build", "--release", "--features", "python", "--message-format", "json-render-diagnostics"]
    say(f"building {label}: cargo build --release --features python in {src} (CARGO_TARGET_DIR={target})")
    t = time.perf_counter()
    # cargo's progress and diagnostics stream to stderr; its JSON messages name the artifacts
    proc = subprocess.run(cmd, cwd=src, env=env, stdout=subprocess.PIPE, text=True)
    libs = []
    for line in proc.stdout.splitlines():
        msg = json.loads(line) if line.startswith("{") else {}
        unit = msg.get("target", {})
        if msg.get("reason") == "compiler-artifact" and unit.get("name") == "sphkit" and "cdylib" in unit["kind"]:
            libs += [Path(f) for f in msg["filenames"] if f.endswith((".so", ".dylib"))]
    status = libs[0].stat() if libs else None
    if proc.returncode != 0:
        raise GateError(f"cargo build of {label} failed (exit {proc.returncode})")
    if not libs:
        raise GateError(f"cargo build of {label} reported no sphkit extension library")
    stamp.write_text(f"{src.resolve()}\n")
    say(f"built {label} in {time.perf_counter() - t:.0f} s")
    return libs[0], status


def install(lib: Path, built: os.stat_result, dest: Path) -> None:
    """Copy ``lib`` beside ``dest`` and rename it over ``dest`` (a process that loaded the old
    file keeps it), if it is still the file cargo finished with (``built``) before and after
    the copy: another build in the shared target directory may replace it at any time."""

    def same(st: os.stat_result) -> bool:
        return (st.st_ino, st.st_mtime_ns, st.st_size) == (built.st_ino, built.st_mtime_ns, built.st_size)

    tmp = dest.with_name(dest.name + ".new")
    if same(lib.stat()):
        shutil.copy2(lib, tmp)
        if same(lib.stat()):
            tmp.replace(dest)
            return
        tmp.unlink()
    raise GateError(f"{lib} was replaced by another build in the target directory before it was copied")


def build_tree(src: Path, target: Path, label: str, dest: Path, attempts: int = 3) -> None:
    """Build ``src`` and install its extension at ``dest``, building again when a concurrent
    build in the shared target directory replaced the library before it was copied."""
    for attempt in range(attempts):
        lib, built = cargo_build(src, target, label)
        try:
            install(lib, built, dest)
            return
        except GateError as exc:
            if attempt == attempts - 1:
                raise
            say(f"{exc}; building again")


def same_sources(sha: str) -> bool:
    """Whether the working tree's Rust sources and manifests are those of ``sha``."""
    proc = subprocess.run(
        ["git", "diff", "--quiet", sha, "--", "src", "Cargo.toml", "Cargo.lock", "build.rs"], cwd=ROOT
    )
    return proc.returncode == 0


def reference_tree(sha: str, cache: Path, target: Path | None) -> Path:
    """The reference worktree with its extension built (``target`` None: no build, it must exist)."""
    path = cache / sha
    marker = path / MARKER
    built = marker.is_file() and marker.read_text().strip() == sha and (path / "python" / EXTENSION).is_file()
    if built and git("rev-parse", "HEAD", cwd=path, check=False) == sha:
        say(f"reusing the reference build at {path}")
        return path
    if target is None:
        raise GateError(f"no reference build at {path}: run the gate without --no-build once")
    path = worktree(sha, cache)
    marker.unlink(missing_ok=True)
    build_tree(path, target, f"the reference {sha[:10]}", path / "python" / EXTENSION)
    marker.write_text(sha + "\n")
    return path


def python_dir(path: Path) -> Path:
    """The folder holding the sphkit package: ``path`` itself or its python/ folder."""
    for d in (path, path / "python"):
        if (d / "sphkit" / "__init__.py").is_file():
            return d.resolve()
    raise GateError(f"no sphkit package in {path} or {path / 'python'}")


def stale_sources(tree: Path) -> bool:
    """Whether a Rust source of ``tree`` is newer than its built extension."""
    ext = tree / "python" / EXTENSION
    if not ext.is_file():
        return False
    built = ext.stat().st_mtime
    return any(p.stat().st_mtime > built for p in (tree / "src").rglob("*.rs"))


# --- the measurements --------------------------------------------------------------------


def runner(dirs: dict[str, Path], tiny: bool, repeats: int | None, timeout: float) -> Callable[[str, str], float]:
    """``run(side, case)``: one process of bench/headline.py against that side's tree."""
    env = {k: v for k, v in os.environ.items() if k != "RAYON_NUM_THREADS"}  # rayon's default pool

    def run(side: str, case: str) -> float:
        d = dirs[side]
        cmd = [sys.executable, str(HEADLINE), "--case", case, *(["--tiny"] if tiny else [])]
        cmd += ["--repeats", str(repeats)] if repeats else []
        path = os.pathsep.join(p for p in (str(d), env.get("PYTHONPATH", "")) if p)
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, env={**env, "PYTHONPATH": path}, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise GateError(f"{case} took over {timeout:.0f} s") from None
        if proc.returncode != 0:
            last = proc.stderr.strip().splitlines()
            raise GateError(last[-1] if last else f"exit {proc.returncode}")
        try:
            result = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, ValueError):
            raise GateError(f"{case} printed no result line") from None
        # a sphkit installed elsewhere must not stand in for the tree's
        if not Path(result["sphkit"]).resolve().is_relative_to(d):
            raise GateError(f"imported sphkit from {result['sphkit']}, not from {d}")
        return float(result["seconds"])

    return run


def main(argv: list[str] | None = None) -> int:
    """Build, measure, print the table; the exit status says whether a case is slower."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--ref", help="the reference commit (a sha, a branch, HEAD~1...)")
    which.add_argument("--ref-path", type=Path, help="an already built tree (or its python/ folder) as the reference")
    ap.add_argument("--rounds", type=int, default=5, help="alternated rounds per case (default 5)")
    ap.add_argument("--extra-rounds", type=int, default=2, help="more rounds for a case over the threshold (2)")
    ap.add_argument("--tiny", action="store_true", help="the cases' small sizes (about a minute in all)")
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of: {', '.join(CASES)}")
    ap.add_argument("--threshold", type=float, default=0.10, help="slower means a ratio above 1 + this (0.10)")
    ap.add_argument("--repeats", type=int, default=None, help="timed runs per process (default: each case's own)")
    ap.add_argument("--no-build", action="store_true", help="use the existing builds of both trees")
    ap.add_argument(
        "--new-path",
        type=Path,
        default=None,
        help="with --no-build: an installed or built tree to measure instead of the working tree",
    )
    ap.add_argument(
        "--cache",
        type=Path,
        default=Path(os.environ.get("SPHKIT_GATE_CACHE", "/tmp/sphkit-gate")),
        help="where the reference worktrees live (default $SPHKIT_GATE_CACHE or /tmp/sphkit-gate)",
    )
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds a case's process may take (1800)")
    ap.add_argument("--out", default=None, help="also write the table (Markdown) here")
    args = ap.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in CASES]
    if unknown or not cases:
        ap.error(f"unknown cases {unknown}; the cases: {', '.join(CASES)}")
    if args.rounds < 1 or args.threshold < 0:
        ap.error("--rounds must be at least 1 and --threshold non-negative")
    if args.new_path is not None and not args.no_build:
        ap.error("--new-path measures a tree as it is: give --no-build with it")
    try:
        t0 = time.perf_counter()
        target = None if args.no_build else target_directory()
        if args.ref_path is not None:
            ref_dir, ref_label = python_dir(args.ref_path), tree_label(args.ref_path.resolve())
        else:
            sha = resolve(args.ref)
            ref_dir = python_dir(reference_tree(sha, args.cache, target))
            ref_label = git("rev-parse", "--short", sha)
        t_ref = time.perf_counter() - t0
        if target is not None:
            build_tree(ROOT, target, "the working tree", ROOT / "python" / EXTENSION)
        elif args.new_path is None and stale_sources(ROOT):
            say("note: src/ has changes newer than python/sphkit/_native.abi3.so (--no-build)")
        t_builds = time.perf_counter() - t0
        new_dir = python_dir(ROOT if args.new_path is None else args.new_path)
        for d in (ref_dir, new_dir):
            if not (d / EXTENSION).is_file():
                raise GateError(f"{d / EXTENSION} is missing: build it (make dev) or drop --no-build")
        # different Rust sources must give different extensions; the same file means a stale build
        identical = filecmp.cmp(ref_dir / EXTENSION, new_dir / EXTENSION, shallow=False)
        if identical and args.ref_path is None and not same_sources(sha):
            raise GateError(
                "the two trees' extensions are the same file although their Rust sources differ: "
                "a stale build (run without --no-build)"
            )
    except GateError as exc:
        say(f"error: {exc}")
        return 2
    say(f"reference: {ref_dir}; working tree: {new_dir}")
    load_start = os.getloadavg()[0]
    t1 = time.perf_counter()
    samples = compare(
        cases,
        runner({"ref": ref_dir, "new": new_dir}, args.tiny, args.repeats, args.timeout),
        args.rounds,
        args.threshold,
        args.extra_rounds,
        log=say,
    )
    t_run = time.perf_counter() - t1
    threads = ", ".join(f"{k}={os.environ[k]}" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ)
    header = [
        f"Benchmark gate: working tree {tree_label(ROOT)} against reference {ref_label}"
        f"{' (tiny sizes)' if args.tiny else ''}; {cpu_model()}, {os.cpu_count()} cores"
        f"{'; ' + threads if threads else ''}; load average {load_start:.2f} at the start, "
        f"{os.getloadavg()[0]:.2f} at the end.  ",
        f"Medians over alternated rounds ({args.rounds}, +{args.extra_rounds} for a case over the threshold) of each "
        f"process's median; slower means new / ref above {1 + args.threshold:.2f}. Builds {t_builds:.0f} s "
        f"(reference {t_ref:.0f} s), measurements {t_run:.0f} s.",
    ]
    report(table(samples, args.threshold, header), args.out)
    return exit_status(samples, args.threshold)


if __name__ == "__main__":
    sys.exit(main())
